//! The health check of the filter state, run after every frame: no NaN or Inf in the mean, and a
//! covariance that is symmetric (to `1e-9` of its largest entry) and positive semidefinite.
//!
//! Not definite: a new clone is an exact copy of the current pose, so right after cloning the
//! covariance is singular by construction, and a calibration block held fixed has exactly zero
//! rows and columns (`state.rs`). So the check is a Cholesky factorization of `P + eps max|P| I`
//! with `eps = 1e-9`: it succeeds for every positive semidefinite `P` and fails once an eigenvalue
//! is below `-eps max|P|`, i.e. when rounding or a bad update made the covariance indefinite. (An
//! eigendecomposition would say the same at ten times the cost.)

use crate::error::FilterError;
use crate::state::FilterState;
use nalgebra::DMatrix;

/// Relative asymmetry `max |P - P^T| / max |P|` the covariance may have, and the relative ridge
/// `eps` of the semidefiniteness test.
const SYMMETRY_TOLERANCE: f64 = 1e-9;

/// `Ok` if `state` is healthy (module docs), else [`FilterError::Unhealthy`] saying what failed.
pub fn check_health(state: &FilterState) -> Result<(), FilterError> {
    let unhealthy = |what: String| Err(FilterError::Unhealthy { t: state.t, what });
    let x = &state.imu;
    let c = &state.calibration;
    let mean_finite = x.r_ig.matrix().iter().all(|v| v.is_finite())
        && [x.b_g, x.v_gi, x.b_a, x.p_gi, c.p_ci]
            .iter()
            .all(|v| v.iter().all(|e| e.is_finite()))
        && c.r_ci.matrix().iter().all(|v| v.is_finite())
        && c.t_d.is_finite()
        && state.clones.iter().all(|k| {
            k.pose.r_ig.matrix().iter().all(|v| v.is_finite())
                && k.pose.p_gi.iter().all(|v| v.is_finite())
        });
    if !mean_finite {
        return unhealthy("the state holds a NaN or Inf".into());
    }
    let p = &state.covariance;
    if !p.iter().all(|v| v.is_finite()) {
        return unhealthy("the covariance holds a NaN or Inf".into());
    }
    let scale = p.amax();
    let asymmetry = (p - p.transpose()).amax();
    if asymmetry > SYMMETRY_TOLERANCE * scale {
        return unhealthy(format!(
            "the covariance is not symmetric (max |P - P^T| = {asymmetry:e}, max |P| = {scale:e})"
        ));
    }
    let ridged = p + DMatrix::identity(p.nrows(), p.ncols()) * (SYMMETRY_TOLERANCE * scale);
    if ridged.cholesky().is_none() {
        return unhealthy("the covariance is not positive semidefinite".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use vicalib_shared::geometry::{Rot3, Vec3};
    use vicalib_shared::state::{Calibration, ImuState};

    fn state(covariance: DMatrix<f64>) -> FilterState {
        let imu = ImuState::at_rest(Rot3::identity(), Vec3::zeros());
        let calibration = Calibration {
            r_ci: Rot3::identity(),
            p_ci: Vec3::zeros(),
            t_d: 0.0,
        };
        FilterState::new(0.0, imu, calibration, covariance)
    }

    #[test]
    fn healthy_states_pass_and_each_failure_is_named() {
        let n = crate::state::CLONES;
        let mut p = DMatrix::identity(n, n);
        // A fixed block (zero rows and columns) is allowed.
        for i in 15..18 {
            p[(i, i)] = 0.0;
        }
        assert_eq!(check_health(&state(p.clone())), Ok(()));
        let message = |s: &FilterState| check_health(s).unwrap_err().to_string();
        let mut nan = state(p.clone());
        nan.imu.v_gi.x = f64::NAN;
        assert!(message(&nan).contains("NaN"));
        let mut asym = p.clone();
        asym[(0, 1)] = 1e-3;
        assert!(message(&state(asym)).contains("not symmetric"));
        let mut indefinite = p.clone();
        indefinite[(4, 4)] = -1e-6;
        assert!(message(&state(indefinite)).contains("not positive semidefinite"));
        // A clone-like exact copy of a row and column is singular but semidefinite.
        let mut copy = p.clone();
        copy[(0, 1)] = 1.0;
        copy[(1, 0)] = 1.0;
        assert_eq!(check_health(&state(copy)), Ok(()));
        let mut inf = p;
        inf[(2, 2)] = f64::INFINITY;
        assert!(message(&state(inf)).contains("covariance holds"));
    }
}
