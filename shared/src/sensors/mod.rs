//! Aiding-sensor models: camera, range/bearing, the time-shifted feature measurement, global pose.

pub mod camera;

pub use camera::PinholeRadtan;
