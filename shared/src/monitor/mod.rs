//! The degenerate-motion monitor: tells, while it happens, which calibration directions the motion
//! cannot support.
//!
//! - `motion.rs`: the motion classifier over a sliding window of IMU samples and estimated states;
//! - `edges.rs`: the class must hold on every sub-window too (edge consistency);
//! - `change_point.rs`: where the motion started satisfying a class (the rewind's target);
//! - `directions.rs`: the calibration directions each class cannot support (Table I, Lemmas 1-5 and
//!   the measured analysis);
//! - `events.rs`: stretches, events and `degeneracy.csv`;
//! - `history.rs`: the classifier over a dataset's IMU and an estimator's [`RunHistory`];
//! - `information.rs`: the second, independent detector: the information each calibration direction
//!   receives from a sliding window, and the held directions of the protection option;
//! - `online.rs`: the classifier inside an estimator (a bounded window fed as it runs) and the
//!   directions protection holds from the motion (`monitor.hold`);
//! - `rewind.rs`: the calibration history of the last window and the rewind over the
//!   classifier's latency (`monitor.rewind`);
//! - `two_stage.rs`: the restart-near-truth setup of the protection checks.
//!
//! [`RunHistory`]: crate::estimate::RunHistory

pub mod change_point;
pub mod directions;
pub mod edges;
#[cfg(test)]
mod edges_tests;
pub mod events;
pub mod history;
pub mod information;
pub mod motion;
pub mod online;
#[cfg(test)]
mod rate_tests;
pub mod rewind;
#[cfg(test)]
mod tests;
pub mod two_stage;

pub use directions::{unsupported_directions, Direction};
pub use events::{
    degeneracy_csv, information_events, motion_events, stretches, summary, write_degeneracy_csv,
    Edge, Event, Stretch,
};
pub use history::{monitor_history, MotionReport};
pub use motion::{
    classify_stream, classify_window, Classification, MotionMonitorConfig, StateSample, Thresholds,
};
