//! Pinhole camera with radial-tangential (Brown-Conrady, `k1, k2, p1, p2`) distortion.

use serde::{Deserialize, Serialize};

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
