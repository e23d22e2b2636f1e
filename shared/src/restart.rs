//! The sigmas a calibration restarts with when the data reject it (an inconsistency report,
//! [`crate::rejection`]): the MSCKF's re-initialization (`filter/src/reinit.rs`) and the
//! smoother's calibration restart (`smoother/src/recovery.rs`) use the same ones.
//!
//! 0.3 rad and 0.05 s are the accuracy of the rate initializer ([`crate::calibration_init`]) with
//! 1 px noise at 10 Hz (translation parallax limits it: within 14 deg and 52 ms in its tests), and
//! 1 m for `p_CI`, which no restart re-estimates (its error is whatever the rejected prior's was; a
//! lever arm is rarely longer).

/// Rotation (rad), translation (m), time offset (s).
pub const RESTART_SIGMAS: (f64, f64, f64) = (0.3, 1.0, 0.05);
