//! The grasp judge (in progress).
