//! Multi-view triangulation of a feature in anchored inverse depth, with a conditioning check.
//!
//! 1. Linear start: the point closest to all viewing rays, `sum (I - b_i b_i^T) (p - c_i) = 0`, with
//!    `b_i` the unit ray in {G} of the undistorted pixel and `c_i` the camera centre of view `i`.
//! 2. Gauss-Newton on `x = [alpha, beta, rho]` in the first view (the anchor), minimizing the
//!    whitened residuals of the shared model [`inverse_depth_measurement`] (pixels through the
//!    distortion, plus the range when it is measured), with step halving when the cost rises.
//! 3. Accepted when the depth `1 / rho` lies in `[min_depth, max_depth]` and the whitened normal
//!    matrix `J^T J` has condition number at most `max_condition`; else rejected (a short baseline
//!    leaves `rho` nearly unobserved: its column of `J` is about `f b` for a baseline `b` across the
//!    ray, so the condition number grows as `1 / b^2`).

use crate::config::TriangulationConfig;
use nalgebra::{Matrix3, Vector3};
use vicalib_shared::geometry::Vec3;
use vicalib_shared::sensors::{
    anchor_camera, global_from_inverse_depth, inverse_depth_from_global, inverse_depth_measurement,
    ImuPose, MeasurementKind, PinholeRadtan, PoseAtMeasurement,
};
use vicalib_shared::state::Calibration;

/// Gauss-Newton stops when a step moves `[alpha, beta, rho]` by less than this, relative (far below
/// what one pixel of noise changes).
const CONVERGED: f64 = 1e-7;

/// One observation of the feature: the pose it was taken from and the measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    pub pose: ImuPose,
    /// Measured `z` in the rows of [`MeasurementKind::stack`].
    pub z: Vector3<f64>,
}

/// The camera and noise shared by all views.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensor {
    pub kind: MeasurementKind,
    pub camera: PinholeRadtan,
    /// 1-sigma per row of `z` (rows as `z`).
    pub sigma: Vector3<f64>,
}

/// Why a feature was not triangulated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rejection {
    /// The rays are (nearly) parallel or a pixel cannot be undistorted.
    NoIntersection,
    /// The point falls behind a camera during or after the iterations.
    BehindCamera,
    /// Depth outside the configured range.
    Depth,
    /// The normal matrix is ill-conditioned.
    IllConditioned,
}

/// A triangulated feature.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangulated {
    /// `[alpha, beta, rho]` in the anchor camera (the first view).
    pub inverse_depth: Vec3,
    /// The feature in {G}.
    pub p_gf: Vec3,
    /// Condition number of the whitened normal matrix.
    pub condition: f64,
}

/// Triangulates from `views` (at least two; the first is the anchor) seen through `calibration`.
pub fn triangulate(
    views: &[View],
    sensor: &Sensor,
    calibration: &Calibration,
    config: &TriangulationConfig,
) -> Result<Triangulated, Rejection> {
    let anchor = views.first().ok_or(Rejection::NoIntersection)?.pose;
    let start = linear_start(views, sensor, calibration)?;
    let mut x =
        inverse_depth_from_global(&anchor, calibration, &start).ok_or(Rejection::BehindCamera)?;
    let (mut normal, mut gradient, mut cost) =
        normal_equations(views, sensor, calibration, &x).ok_or(Rejection::BehindCamera)?;
    for _ in 0..config.max_iterations {
        let step = normal
            .cholesky()
            .ok_or(Rejection::IllConditioned)?
            .solve(&gradient);
        let mut scale = 1.0;
        let mut accepted = None;
        for _ in 0..8 {
            let trial = x + step * scale;
            if let Some(eq) = normal_equations(views, sensor, calibration, &trial) {
                if eq.2 <= cost {
                    accepted = Some((trial, eq));
                    break;
                }
            }
            scale *= 0.5;
        }
        let Some((trial, eq)) = accepted else { break };
        let moved = (trial - x).norm();
        x = trial;
        (normal, gradient, cost) = eq;
        if moved <= CONVERGED * x.norm() {
            break;
        }
    }
    let depth = 1.0 / x.z;
    if !(config.min_depth..=config.max_depth).contains(&depth) {
        return Err(Rejection::Depth);
    }
    let eigen = normal.symmetric_eigenvalues();
    let condition = eigen.max() / eigen.min();
    if !(condition > 0.0 && condition <= config.max_condition) {
        return Err(Rejection::IllConditioned);
    }
    let point =
        global_from_inverse_depth(&anchor, calibration, &x).ok_or(Rejection::BehindCamera)?;
    Ok(Triangulated {
        inverse_depth: x,
        p_gf: point.p_gf,
        condition,
    })
}

/// The point nearest to all rays: `[sum (I - b b^T)] p = sum (I - b b^T) c`.
fn linear_start(
    views: &[View],
    sensor: &Sensor,
    calibration: &Calibration,
) -> Result<Vec3, Rejection> {
    let pixel_row = usize::from(sensor.kind.measures_range());
    let mut a = Matrix3::zeros();
    let mut rhs = Vec3::zeros();
    for view in views {
        let pixel = view.z.fixed_rows::<2>(pixel_row).into_owned();
        let m = sensor
            .camera
            .undistort(&pixel)
            .map_err(|_| Rejection::NoIntersection)?;
        let (r_cg, centre) = anchor_camera(&view.pose, calibration);
        let b = (r_cg.inverse() * Vec3::new(m.x, m.y, 1.0)).normalize();
        let projector = Matrix3::identity() - b * b.transpose();
        a += projector;
        rhs += projector * centre;
    }
    let chol = a.cholesky().ok_or(Rejection::NoIntersection)?;
    let eigen = a.symmetric_eigenvalues();
    // Parallel rays leave one eigenvalue of A at zero.
    if eigen.min() <= 1e-12 * eigen.max() {
        return Err(Rejection::NoIntersection);
    }
    Ok(chol.solve(&rhs))
}

/// `(J^T J, J^T r, r^T r)` of the whitened residuals at `x`; `None` if a view cannot see the point.
fn normal_equations(
    views: &[View],
    sensor: &Sensor,
    calibration: &Calibration,
    x: &Vec3,
) -> Option<(Matrix3<f64>, Vec3, f64)> {
    let anchor = views.first()?.pose;
    let dim = sensor.kind.dim();
    let mut normal = Matrix3::zeros();
    let mut gradient = Vec3::zeros();
    let mut cost = 0.0;
    for view in views {
        let pose = PoseAtMeasurement {
            r_ig: view.pose.r_ig,
            p_gi: view.pose.p_gi,
            v_gi: Vec3::zeros(),
            w_i: Vec3::zeros(),
        };
        let m =
            inverse_depth_measurement(sensor.kind, &sensor.camera, &pose, calibration, &anchor, x)?;
        for row in 0..dim {
            let weight = 1.0 / sensor.sigma[row];
            let r = (view.z[row] - m.observation.z[row]) * weight;
            let j = m.inverse_depth.row(row).transpose() * weight;
            normal += j * j.transpose();
            gradient += j * r;
            cost += r * r;
        }
    }
    Some((normal, gradient, cost))
}

#[cfg(test)]
mod tests {
    use super::*;
    use vicalib_shared::geometry::{exp_so3, Rot3};
    use vicalib_shared::sensors::feature_measurement;

    fn calibration() -> Calibration {
        Calibration {
            r_ci: exp_so3(&Vec3::new(0.02, -0.01, 0.03)),
            p_ci: Vec3::new(0.01, 0.02, 0.02),
            t_d: 0.0,
        }
    }

    fn sensor() -> Sensor {
        let camera = PinholeRadtan {
            distortion: [-0.28, 0.07, 2e-4, 2e-5],
            ..PinholeRadtan::default()
        };
        Sensor {
            kind: MeasurementKind::Bearing,
            camera,
            sigma: Vector3::new(1.0, 1.0, 1.0),
        }
    }

    /// Poses looking along +x of {G} (camera z), spread by `baseline` along y.
    fn poses(count: usize, baseline: f64) -> Vec<ImuPose> {
        // R_GI maps the camera axis (approx. IMU z) to global x.
        let r_gi = Rot3::from_matrix_unchecked(nalgebra::Matrix3::new(
            0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
        ));
        (0..count)
            .map(|k| {
                let s = k as f64 / (count - 1).max(1) as f64;
                ImuPose {
                    r_ig: (r_gi * exp_so3(&Vec3::new(0.01 * s, -0.02 * s, 0.03 * s))).inverse(),
                    p_gi: Vec3::new(0.1 * s, baseline * s, 0.05 * s),
                }
            })
            .collect()
    }

    fn views(poses: &[ImuPose], p_gf: &Vec3, noise: f64) -> Vec<View> {
        let (s, c) = (sensor(), calibration());
        poses
            .iter()
            .enumerate()
            .map(|(k, pose)| {
                let at = PoseAtMeasurement {
                    r_ig: pose.r_ig,
                    p_gi: pose.p_gi,
                    v_gi: Vec3::zeros(),
                    w_i: Vec3::zeros(),
                };
                let z = feature_measurement(s.kind, &s.camera, &at, &c, p_gf)
                    .unwrap()
                    .observation
                    .z;
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                let wiggle = noise * Vector3::new(sign, (k as f64 * 1.7).sin(), 0.0);
                View {
                    pose: *pose,
                    z: z + wiggle,
                }
            })
            .collect()
    }

    #[test]
    fn noise_free_views_give_the_point_back() {
        let p_gf = Vec3::new(6.0, 0.8, -0.5);
        let v = views(&poses(6, 0.5), &p_gf, 0.0);
        let t = triangulate(
            &v,
            &sensor(),
            &calibration(),
            &TriangulationConfig::default(),
        )
        .unwrap();
        assert!((t.p_gf - p_gf).norm() < 1e-9, "{}", t.p_gf);
    }

    #[test]
    fn noisy_views_land_near_the_point_and_gauss_newton_beats_the_linear_start() {
        let p_gf = Vec3::new(5.0, -0.7, 0.4);
        let v = views(&poses(8, 0.6), &p_gf, 1.0);
        let (s, c) = (sensor(), calibration());
        let t = triangulate(&v, &s, &c, &TriangulationConfig::default()).unwrap();
        assert!((t.p_gf - p_gf).norm() < 0.1, "{}", t.p_gf);
        let cost = |p: &Vec3| {
            let x = inverse_depth_from_global(&v[0].pose, &c, p).unwrap();
            normal_equations(&v, &s, &c, &x).unwrap().2
        };
        assert!(cost(&t.p_gf) < cost(&linear_start(&v, &s, &c).unwrap()));
        // The optimum: no smaller cost at the true point.
        assert!(cost(&t.p_gf) <= cost(&p_gf));
    }

    #[test]
    fn short_baselines_and_bad_depths_are_rejected() {
        let p_gf = Vec3::new(6.0, 0.3, 0.2);
        let config = TriangulationConfig::default();
        // Five views within 0.1 mm of each other.
        let close: Vec<ImuPose> = poses(5, 1e-4)
            .into_iter()
            .map(|mut p| {
                p.p_gi = Vec3::new(0.0, p.p_gi.y, 0.0);
                p
            })
            .collect();
        let tiny = views(&close, &p_gf, 0.0);
        assert_eq!(
            triangulate(&tiny, &sensor(), &calibration(), &config).map(|_| ()),
            Err(Rejection::IllConditioned)
        );
        let near = TriangulationConfig {
            min_depth: 10.0,
            ..config
        };
        let v = views(&poses(6, 0.5), &p_gf, 0.0);
        assert_eq!(
            triangulate(&v, &sensor(), &calibration(), &near).map(|_| ()),
            Err(Rejection::Depth)
        );
    }
}
