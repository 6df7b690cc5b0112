//! Simulation benchmark for RAAP: procedural MuJoCo scenes (UR5e + Robotiq 2F-85 and one procedural
//! object), scripted demonstrations recorded by an exterior RGB-D camera at 15 Hz, and ground-truth
//! affordances (contact pixel, 2D direction, their 3D sources) per episode.

pub mod camera;
pub mod demo;
pub mod distractors;
pub mod error;
pub mod export;
pub mod generate;
pub mod gt;
pub mod ik;
pub mod objects;
pub mod raycast;
pub mod render;
pub mod robot;
pub mod scene;
pub mod sheet;
pub mod splits;
pub mod task;

pub use camera::{CameraPlacement, PinholeCamera};
pub use demo::{Episode, FrameState, Sim, run_episode};
pub use error::{Result, SimError};
pub use gt::GroundTruth;
pub use render::{Renderer, RgbdFrame};
pub use robot::RobotFiles;
pub use scene::SceneSpec;
pub use task::Task;
