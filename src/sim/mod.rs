//! World sources: what stands in for the camera and the robots when none are
//! attached. No file or device I/O.

pub mod ahead;
pub mod calibrate;
pub mod camera;
pub mod firasim;
pub mod fork;
pub mod kinematic;
pub mod opponent;
pub mod physics;
pub mod receiver;
