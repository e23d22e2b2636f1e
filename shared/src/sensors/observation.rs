//! What a range and/or bearing sensor measures of a point `p_Cf` given in the sensor frame {C}
//! (MODEL.md, paper eq. 9): `z = [l_r ||p_Cf|| ; l_b h_b(p_Cf)]`, with `h_b` the pixel of `p_Cf`
//! through intrinsics and distortion. Rows are always in the order `[range; u; v]`, keeping only the
//! measured ones.

use crate::geometry::Vec3;
use crate::sensors::camera::{PinholeRadtan, MIN_DEPTH};
use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// What is measured of each feature: INTERFACE.md's `--measurement bearing|range|range-bearing`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MeasurementKind {
    #[default]
    Bearing,
    Range,
    RangeBearing,
}

impl MeasurementKind {
    /// Rows per feature measurement: 2 (pixel), 1 (range) or 3 (range then pixel).
    pub fn dim(self) -> usize {
        match self {
            Self::Bearing => 2,
            Self::Range => 1,
            Self::RangeBearing => 3,
        }
    }

    /// The paper's `l_r`: whether the range is measured.
    pub fn measures_range(self) -> bool {
        matches!(self, Self::Range | Self::RangeBearing)
    }

    /// The paper's `l_b`: whether the bearing (pixel) is measured.
    pub fn measures_bearing(self) -> bool {
        matches!(self, Self::Bearing | Self::RangeBearing)
    }

    /// Stacks a range-row value and a pixel-row pair in this kind's row order (`[range; u; v]`,
    /// `[u; v]` or `[range]`), zero-padded to 3 rows. Builds the measured `z` from an observation, or
    /// the per-row noise sigmas from `(range_sigma, [pixel_sigma; 2])`.
    pub fn stack(self, range: f64, pixel: &Vector2<f64>) -> Vector3<f64> {
        let mut z = Vector3::zeros();
        if self.measures_range() {
            z[0] = range;
        }
        if self.measures_bearing() {
            z.fixed_rows_mut::<2>(self.pixel_row()).copy_from(pixel);
        }
        z
    }

    /// First row of the pixel: after the range when there is one.
    fn pixel_row(self) -> usize {
        usize::from(self.measures_range())
    }
}

/// A predicted measurement and its Jacobian `dz / dp_Cf`, in the first [`MeasurementKind::dim`]
/// rows of fixed-size storage; the remaining rows are zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    pub kind: MeasurementKind,
    /// Predicted `z`, rows as in [`MeasurementKind::stack`].
    pub z: Vector3<f64>,
    /// `H_proj = dz / dp_Cf`: range row `p_Cf^T / ||p_Cf||`, pixel rows [`PinholeRadtan::project`]'s.
    pub jacobian: Matrix3<f64>,
}

impl Observation {
    /// Number of meaningful rows of `z` and `jacobian`.
    pub fn dim(&self) -> usize {
        self.kind.dim()
    }
}

/// Predicts what `kind` measures of the point `p_cf` (sensor frame), with `dz / dp_Cf`.
///
/// `None` when the bearing is measured and the point is behind the camera (depth at most
/// [`MIN_DEPTH`]), or when the range is measured and the point is within [`MIN_DEPTH`] of the
/// sensor (where the range is not differentiable).
pub fn observe(kind: MeasurementKind, camera: &PinholeRadtan, p_cf: &Vec3) -> Option<Observation> {
    let mut jacobian = Matrix3::zeros();
    let (mut range, mut pixel) = (0.0, Vector2::zeros());
    if kind.measures_range() {
        range = range_of(p_cf)?;
        jacobian.set_row(0, &(p_cf.transpose() / range));
    }
    if kind.measures_bearing() {
        let (p, h) = camera.project(p_cf)?;
        pixel = p;
        jacobian.fixed_rows_mut::<2>(kind.pixel_row()).copy_from(&h);
    }
    Some(Observation {
        kind,
        z: kind.stack(range, &pixel),
        jacobian,
    })
}

/// The `z` of [`observe`] without its Jacobian (the same arithmetic, for a cost-only evaluation).
pub fn predict(kind: MeasurementKind, camera: &PinholeRadtan, p_cf: &Vec3) -> Option<Vector3<f64>> {
    let range = if kind.measures_range() {
        range_of(p_cf)?
    } else {
        0.0
    };
    let pixel = if kind.measures_bearing() {
        camera.pixel(p_cf)?
    } else {
        Vector2::zeros()
    };
    Some(kind.stack(range, &pixel))
}

/// `||p_Cf||`; `None` within [`MIN_DEPTH`] of the sensor (or NaN).
fn range_of(p_cf: &Vec3) -> Option<f64> {
    let range = p_cf.norm();
    (!(range.is_nan() || range <= MIN_DEPTH)).then_some(range)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::test_support::{
        central_difference, config, euroc_cam0, relative_error, vec3,
    };
    use proptest::prelude::*;

    const KINDS: [MeasurementKind; 3] = [
        MeasurementKind::Bearing,
        MeasurementKind::Range,
        MeasurementKind::RangeBearing,
    ];

    proptest! {
        #![proptest_config(config())]

        #[test]
        fn jacobian_matches_central_differences(lateral in vec3(0.7), z in 0.5..20.0f64) {
            let camera = euroc_cam0();
            let p = Vec3::new(lateral.x * z, lateral.y * z, z);
            for kind in KINDS {
                let analytic = observe(kind, &camera, &p).unwrap().jacobian;
                let numeric = central_difference(|d: &Vec3| observe(kind, &camera, &(p + d)).unwrap().z);
                prop_assert!(relative_error(&numeric, &analytic) < 1e-6, "{kind:?}");
            }
        }
    }

    #[test]
    fn rows_are_range_then_pixel() {
        let camera = euroc_cam0();
        let p = Vec3::new(0.3, -0.2, 2.0);
        let (pixel, h) = camera.project(&p).unwrap();
        let range = p.norm();

        let both = observe(MeasurementKind::RangeBearing, &camera, &p).unwrap();
        assert_eq!(both.dim(), 3);
        assert_eq!(both.z, Vector3::new(range, pixel.x, pixel.y));
        assert_eq!(both.jacobian.fixed_rows::<2>(1), h);

        let bearing = observe(MeasurementKind::Bearing, &camera, &p).unwrap();
        assert_eq!(bearing.z, Vector3::new(pixel.x, pixel.y, 0.0));
        assert_eq!(bearing.jacobian.fixed_rows::<2>(0), h);
        assert_eq!(bearing.jacobian.row(2).norm(), 0.0);

        let ranged = observe(MeasurementKind::Range, &camera, &p).unwrap();
        assert_eq!(ranged.z, Vector3::new(range, 0.0, 0.0));
        assert_eq!(ranged.jacobian.fixed_rows::<2>(1).norm(), 0.0);

        for kind in KINDS {
            assert_eq!(
                kind.stack(range, &pixel),
                observe(kind, &camera, &p).unwrap().z
            );
        }
    }

    #[test]
    fn bearing_needs_the_point_in_front_range_does_not() {
        let camera = euroc_cam0();
        let behind = Vec3::new(0.3, -0.2, -2.0);
        assert!(observe(MeasurementKind::Bearing, &camera, &behind).is_none());
        assert!(observe(MeasurementKind::RangeBearing, &camera, &behind).is_none());
        let ranged = observe(MeasurementKind::Range, &camera, &behind).unwrap();
        assert_eq!(ranged.z[0], behind.norm());
        assert!(observe(MeasurementKind::Range, &camera, &Vec3::zeros()).is_none());
    }

    #[test]
    fn kind_keeps_its_file_names() {
        let names: Vec<String> = KINDS
            .iter()
            .map(|k| serde_json::to_string(k).unwrap())
            .collect();
        assert_eq!(names, ["\"bearing\"", "\"range\"", "\"range-bearing\""]);
        assert_eq!(KINDS.map(MeasurementKind::dim), [2, 1, 3]);
    }
}
