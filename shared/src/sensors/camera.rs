//! Pinhole camera with radial-tangential (Brown-Conrady, `k1, k2, p1, p2`) distortion.
//!
//! A point `p_C = [X, Y, Z]` in the camera frame has normalized coordinates `m = [X/Z, Y/Z]`. The
//! distortion (OpenCV / Kalibr `radtan` convention), with `r2 = x^2 + y^2`,
//!
//! ```text
//!     radial = 1 + k1 r2 + k2 r2^2
//!     x_d = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
//!     y_d = y radial + p1 (r2 + 2 y^2) + 2 p2 x y
//! ```
//!
//! maps `m` to distorted normalized coordinates, and the intrinsics give the pixel
//! `[u, v] = [fx x_d + cx, fy y_d + cy]`.

use crate::geometry::Vec3;
use nalgebra::{Matrix2, Matrix2x3, Vector2};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Points closer to the image plane than this depth (m) are not projected: the projection and its
/// Jacobian (`1/Z`, `X/Z^2`) are not meaningful there, and `Z <= 0` is behind the camera.
pub const MIN_DEPTH: f64 = 1e-3;

/// [`PinholeRadtan::undistort`] stops when `|distort(m) - m_d| <= UNDISTORT_TOLERANCE * max(1, |m_d|)`.
pub const UNDISTORT_TOLERANCE: f64 = 1e-12;

/// Newton iterations allowed to [`PinholeRadtan::undistort`]; it converges quadratically, in a handful
/// of iterations inside the image of any realistic lens.
const UNDISTORT_MAX_ITERATIONS: usize = 50;

/// Intrinsics and distortion of a pinhole camera, as in `sensor.toml`'s `[camera]` table.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PinholeRadtan {
    pub width: u32,
    pub height: u32,
    /// `[fx, fy, cx, cy]` in pixels.
    pub intrinsics: [f64; 4],
    /// `[k1, k2, p1, p2]`.
    pub distortion: [f64; 4],
}

impl Default for PinholeRadtan {
    /// The EuRoC cam0 pinhole of MODEL.md, undistorted.
    fn default() -> Self {
        Self {
            width: 752,
            height: 480,
            intrinsics: [458.654, 457.296, 367.215, 248.375],
            distortion: [0.0; 4],
        }
    }
}

/// [`PinholeRadtan::undistort`] failed: Newton's method did not reach [`UNDISTORT_TOLERANCE`]
/// (the pixel is far outside the region where the distortion is invertible).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UndistortError {
    /// The pixel that was to be undistorted.
    pub pixel: Vector2<f64>,
    /// `|distort(m) - m_d|` at the last iterate (NaN if the iteration broke down).
    pub residual: f64,
}

impl fmt::Display for UndistortError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "undistortion of pixel ({}, {}) did not converge (residual {:e})",
            self.pixel.x, self.pixel.y, self.residual
        )
    }
}

impl std::error::Error for UndistortError {}

impl PinholeRadtan {
    /// Focal length along u (px).
    pub fn fx(&self) -> f64 {
        self.intrinsics[0]
    }

    /// Focal length along v (px).
    pub fn fy(&self) -> f64 {
        self.intrinsics[1]
    }

    /// Principal point u (px).
    pub fn cx(&self) -> f64 {
        self.intrinsics[2]
    }

    /// Principal point v (px).
    pub fn cy(&self) -> f64 {
        self.intrinsics[3]
    }

    /// Distorted normalized coordinates of the normalized point `m` (the module's radtan equations).
    pub fn distort(&self, m: &Vector2<f64>) -> Vector2<f64> {
        let [k1, k2, p1, p2] = self.distortion;
        let (x, y) = (m.x, m.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
        Vector2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// The 2x2 Jacobian `d distort(m) / d m`. With `s = 2 (k1 + 2 k2 r2)` (so `d radial / dx = s x`):
    ///
    /// ```text
    ///     [ radial + s x^2 + 2 p1 y + 6 p2 x     s x y + 2 p1 x + 2 p2 y          ]
    ///     [ s x y + 2 p1 x + 2 p2 y              radial + s y^2 + 6 p1 y + 2 p2 x ]
    /// ```
    pub fn distort_jacobian(&self, m: &Vector2<f64>) -> Matrix2<f64> {
        let [k1, k2, p1, p2] = self.distortion;
        let (x, y) = (m.x, m.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
        let s = 2.0 * (k1 + 2.0 * k2 * r2);
        let off = s * x * y + 2.0 * p1 * x + 2.0 * p2 * y;
        Matrix2::new(
            radial + s * x * x + 2.0 * p1 * y + 6.0 * p2 * x,
            off,
            off,
            radial + s * y * y + 6.0 * p1 * y + 2.0 * p2 * x,
        )
    }

    /// Pixel of the point `p_C` (camera frame) and the 2x3 Jacobian `d pixel / d p_C`:
    ///
    /// ```text
    ///     d pixel / d p_C = diag(fx, fy) * distort_jacobian(m) * [ 1/Z  0    -X/Z^2 ]
    ///                                                            [ 0    1/Z  -Y/Z^2 ]
    /// ```
    ///
    /// `None` when `Z <= MIN_DEPTH` (behind or too close to the camera). The pixel may lie outside the
    /// image: check with [`Self::contains`].
    pub fn project(&self, p_c: &Vec3) -> Option<(Vector2<f64>, Matrix2x3<f64>)> {
        let m = normalized(p_c)?;
        let z = p_c.z;
        let dm_dp = Matrix2x3::new(1.0 / z, 0.0, -m.x / z, 0.0, 1.0 / z, -m.y / z);
        let focal = Matrix2::from_diagonal(&Vector2::new(self.fx(), self.fy()));
        let jacobian = focal * self.distort_jacobian(&m) * dm_dp;
        Some((self.pixel_of_normalized(&m), jacobian))
    }

    /// The pixel of [`Self::project`] without its Jacobian (the same arithmetic, for a cost-only
    /// evaluation). `None` when `Z <= MIN_DEPTH`.
    pub fn pixel(&self, p_c: &Vec3) -> Option<Vector2<f64>> {
        normalized(p_c).map(|m| self.pixel_of_normalized(&m))
    }

    /// Pixel of undistorted normalized coordinates `m`: distortion, then the intrinsics.
    fn pixel_of_normalized(&self, m: &Vector2<f64>) -> Vector2<f64> {
        self.pixel_of_distorted(&self.distort(m))
    }

    /// Normalized (undistorted) coordinates of a pixel: solves `distort(m) = m_d`, with
    /// `m_d = [(u - cx)/fx, (v - cy)/fy]`, by Newton's method from `m = m_d`, until the residual is
    /// at most `UNDISTORT_TOLERANCE * max(1, |m_d|)`.
    pub fn undistort(&self, pixel: &Vector2<f64>) -> Result<Vector2<f64>, UndistortError> {
        let target = Vector2::new(
            (pixel.x - self.cx()) / self.fx(),
            (pixel.y - self.cy()) / self.fy(),
        );
        let tolerance = UNDISTORT_TOLERANCE * target.norm().max(1.0);
        let mut m = target;
        let mut residual = f64::NAN;
        for _ in 0..=UNDISTORT_MAX_ITERATIONS {
            let error = self.distort(&m) - target;
            residual = error.norm();
            if residual <= tolerance {
                return Ok(m);
            }
            match self.distort_jacobian(&m).try_inverse() {
                Some(inverse) if residual.is_finite() => m -= inverse * error,
                _ => break,
            }
        }
        Err(UndistortError {
            pixel: *pixel,
            residual,
        })
    }

    /// Whether the pixel lies in the image rectangle `[0, width) x [0, height)`; NaN is outside.
    pub fn contains(&self, pixel: &Vector2<f64>) -> bool {
        (0.0..f64::from(self.width)).contains(&pixel.x)
            && (0.0..f64::from(self.height)).contains(&pixel.y)
    }

    /// Pixel of distorted normalized coordinates: `[fx x_d + cx, fy y_d + cy]`.
    fn pixel_of_distorted(&self, m_d: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(self.fx() * m_d.x + self.cx(), self.fy() * m_d.y + self.cy())
    }
}

/// Normalized coordinates `m = [X/Z, Y/Z]` of `p_C`; `None` when `Z <= MIN_DEPTH` (or NaN).
fn normalized(p_c: &Vec3) -> Option<Vector2<f64>> {
    let z = p_c.z;
    if z.is_nan() || z <= MIN_DEPTH {
        return None;
    }
    Some(Vector2::new(p_c.x / z, p_c.y / z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::test_support::{central_difference, config, euroc_cam0, relative_error};
    use proptest::prelude::*;

    fn normalized(max: f64) -> impl Strategy<Value = Vector2<f64>> {
        prop::array::uniform2(-max..max).prop_map(|a| Vector2::new(a[0], a[1]))
    }

    proptest! {
        #![proptest_config(config())]

        #[test]
        fn distortion_jacobian_matches_central_differences(m in normalized(0.8)) {
            let camera = euroc_cam0();
            let numeric = central_difference(|d: &Vector2<f64>| camera.distort(&(m + d)));
            let analytic = camera.distort_jacobian(&m);
            prop_assert!(relative_error(&numeric, &analytic) < 1e-6);
        }

        #[test]
        fn projection_jacobian_matches_central_differences(m in normalized(0.7), z in 0.5..20.0f64) {
            let camera = euroc_cam0();
            let p = Vec3::new(m.x * z, m.y * z, z);
            let (_, analytic) = camera.project(&p).unwrap();
            let numeric = central_difference(|d: &Vec3| camera.project(&(p + d)).unwrap().0);
            prop_assert!(relative_error(&numeric, &analytic) < 1e-6);
        }

        #[test]
        fn undistort_inverts_distortion(m in normalized(0.7), z in 0.5..20.0f64) {
            let camera = euroc_cam0();
            let (pixel, _) = camera.project(&Vec3::new(m.x * z, m.y * z, z)).unwrap();
            let back = camera.undistort(&pixel).unwrap();
            prop_assert!((back - m).norm() < 1e-11, "{back} vs {m}");
        }
    }

    #[test]
    fn radial_distortion_scales_along_the_ray() {
        let camera = PinholeRadtan {
            distortion: [-0.28340811, 0.07395907, 0.0, 0.0],
            ..euroc_cam0()
        };
        let m = Vector2::new(0.4, -0.3);
        let r2 = m.norm_squared();
        let expected = m * (1.0 - 0.28340811 * r2 + 0.07395907 * r2 * r2);
        assert!((camera.distort(&m) - expected).norm() < 1e-15);
    }

    #[test]
    fn tangential_distortion_follows_the_opencv_convention() {
        // p1 alone on the y axis: x_d = 0, y_d = y + 3 p1 y^2.
        let camera = PinholeRadtan {
            distortion: [0.0, 0.0, 0.01, 0.0],
            ..euroc_cam0()
        };
        let d = camera.distort(&Vector2::new(0.0, 0.5));
        assert!((d - Vector2::new(0.0, 0.5 + 3.0 * 0.01 * 0.25)).norm() < 1e-15);
        // p2 alone on the x axis: x_d = x + 3 p2 x^2, y_d = 0.
        let camera = PinholeRadtan {
            distortion: [0.0, 0.0, 0.0, 0.01],
            ..euroc_cam0()
        };
        let d = camera.distort(&Vector2::new(0.5, 0.0));
        assert!((d - Vector2::new(0.5 + 3.0 * 0.01 * 0.25, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn points_behind_or_on_the_image_plane_are_not_projected() {
        let camera = euroc_cam0();
        assert!(camera.project(&Vec3::new(0.1, 0.1, -1.0)).is_none());
        assert!(camera.project(&Vec3::new(0.1, 0.1, 0.0)).is_none());
        assert!(camera.project(&Vec3::new(0.1, 0.1, MIN_DEPTH)).is_none());
        assert!(camera.project(&Vec3::new(0.1, 0.1, f64::NAN)).is_none());
        let (pixel, _) = camera
            .project(&Vec3::new(0.0, 0.0, 2.0 * MIN_DEPTH))
            .unwrap();
        assert_eq!(pixel, Vector2::new(camera.cx(), camera.cy()));
    }

    #[test]
    fn undistort_reports_pixels_outside_the_invertible_region() {
        // r_d = r - 0.5 r^3 never exceeds sqrt(2/3) / 1.5 ~= 0.544: r_d = 1 has no preimage.
        let camera = PinholeRadtan {
            distortion: [-0.5, 0.0, 0.0, 0.0],
            ..euroc_cam0()
        };
        let pixel = Vector2::new(camera.cx() + camera.fx(), camera.cy());
        let error = camera.undistort(&pixel).unwrap_err();
        assert_eq!(error.pixel, pixel);
        assert!(error.residual.is_nan() || error.residual > UNDISTORT_TOLERANCE);
        assert!(camera.undistort(&Vector2::new(f64::NAN, 1.0)).is_err());
    }

    #[test]
    fn contains_is_the_image_rectangle() {
        let camera = euroc_cam0();
        assert!(camera.contains(&Vector2::new(0.0, 0.0)));
        assert!(camera.contains(&Vector2::new(751.9, 479.9)));
        assert!(!camera.contains(&Vector2::new(752.0, 10.0)));
        assert!(!camera.contains(&Vector2::new(10.0, 480.0)));
        assert!(!camera.contains(&Vector2::new(-0.1, 10.0)));
        assert!(!camera.contains(&Vector2::new(f64::NAN, 10.0)));
    }

    #[test]
    fn accessors_read_the_intrinsics() {
        let camera = euroc_cam0();
        assert_eq!(
            [camera.fx(), camera.fy(), camera.cx(), camera.cy()],
            camera.intrinsics
        );
    }
}
