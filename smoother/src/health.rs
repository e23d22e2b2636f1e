//! The health checks of the window.
//!
//! - After every solve ([`Smoother::step`]): every keyframe state, the calibration and every
//!   feature's parameters are finite, else [`SmootherError::Unhealthy`]: the run stops rather than
//!   carry a NaN on.
//! - [`Smoother::health`], for tests to call after every step: the above, and the window's
//!   information (features eliminated, prior included) finite, symmetric to `1e-9` of its largest
//!   entry and positive definite (the prior fixes every direction, so it must be definite). It
//!   relinearizes the window, about the cost of one solver iteration.

use crate::{Smoother, SmootherError};
use vicalib_shared::geometry::Vec3;
use vicalib_shared::state::ImuState;

/// Relative asymmetry `max |H - H^T| / max |H|` the information may have.
const SYMMETRY_TOLERANCE: f64 = 1e-9;

fn finite(v: &Vec3) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn state_finite(x: &ImuState) -> bool {
    x.r_ig.matrix().iter().all(|v| v.is_finite())
        && [x.b_g, x.v_gi, x.b_a, x.p_gi].iter().all(finite)
}

impl Smoother<'_> {
    /// The check after every solve (module docs).
    pub(crate) fn check_finite(&self) -> Result<(), SmootherError> {
        let Some(window) = &self.window else {
            return Ok(());
        };
        let c = &window.calibration;
        let ok = window.keyframes.iter().all(|k| state_finite(&k.state))
            && c.r_ci.matrix().iter().all(|v| v.is_finite())
            && finite(&c.p_ci)
            && c.t_d.is_finite()
            && window.features.values().all(|f| finite(&f.params));
        if ok {
            return Ok(());
        }
        let t = window.keyframes.last().map_or(f64::NAN, |k| k.t);
        Err(SmootherError::Unhealthy {
            t,
            what: "the window holds a NaN or Inf".into(),
        })
    }

    /// The full check (module docs).
    pub fn health(&self) -> Result<(), SmootherError> {
        self.check_finite()?;
        let Some(h) = self.information(true)? else {
            return Ok(());
        };
        let t = self
            .window
            .as_ref()
            .and_then(|w| w.keyframes.last())
            .map_or(f64::NAN, |k| k.t);
        let unhealthy = |what: String| Err(SmootherError::Unhealthy { t, what });
        if !h.iter().all(|v| v.is_finite()) {
            return unhealthy("the window information holds a NaN or Inf".into());
        }
        let (scale, asymmetry) = (h.amax(), (&h - h.transpose()).amax());
        if asymmetry > SYMMETRY_TOLERANCE * scale {
            return unhealthy(format!(
                "the window information is not symmetric (max |H - H^T| = {asymmetry:e})"
            ));
        }
        if h.cholesky().is_none() {
            return unhealthy("the window information is not positive definite".into());
        }
        Ok(())
    }
}
