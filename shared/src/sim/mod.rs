//! Simulator of IMU, feature and global-pose measurements along a trajectory.
