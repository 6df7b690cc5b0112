//! Lifting a 2D affordance to 3D and reaching it, with nothing but a pinhole camera and a depth image — no
//! simulator — so a real robot and `raap-query` use the same code as the MuJoCo benchmark:
//!
//! - [`cloud`]: depth → the object's point cloud in world, the contact's surface point, normals;
//! - [`lift`]: the direction rule (normal, gravity or the tangent that projects onto the 2D direction);
//! - [`grasp`]: the antipodal grasp sampler for a parallel gripper;
//! - [`kinematics`]: DH chains (UR5e, FR3) and damped-least-squares IK within joint limits.

pub mod cloud;
mod error;
pub mod grasp;
pub mod kinematics;
pub mod lift;

pub use error::{LiftError, Result};
pub use lift::{Affordance3d, LiftOptions, lift};
