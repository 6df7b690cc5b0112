//! The arms of the benchmark and their grippers, composed as MJCF text around the installed model files:
//! the UR5e with the Robotiq 2F-85 (Menagerie, the default) and the Franka FR3 with the Franka Hand
//! (Menagerie's FR3 with the Panda hand, as PyPI `franky-sim` ships it). [`ArmSpec`] names what the rest of
//! the crate drives: joints, servos, the pinch site, the gripper's actuator and its pads.

mod arm_q;
mod compose;

pub use arm_q::{ArmQ, MAX_ARM_DOF};

use crate::error::{Result, SimError};
use std::path::{Path, PathBuf};

/// Which arm (and its gripper) a scene is built around.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Arm {
    /// UR5e + Robotiq 2F-85.
    #[default]
    Ur5e,
    /// Franka FR3 + Franka Hand.
    Fr3,
}

impl Arm {
    pub const ALL: [Arm; 2] = [Arm::Ur5e, Arm::Fr3];

    pub fn spec(self) -> &'static ArmSpec {
        match self {
            Arm::Ur5e => &UR5E,
            Arm::Fr3 => &FR3,
        }
    }

    pub fn id(self) -> &'static str {
        self.spec().id
    }
}

impl std::str::FromStr for Arm {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self> {
        Arm::ALL
            .into_iter()
            .find(|a| a.id() == s)
            .ok_or_else(|| SimError::Other(format!("unknown arm {s:?} (known: ur5e, fr3)")))
    }
}

impl std::fmt::Display for Arm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

/// What the simulation drives of one arm + gripper, by the names in the composed model.
#[derive(Debug)]
pub struct ArmSpec {
    /// `ur5e`, `fr3` (the daemon's envelope names, the executor's `--arm`).
    pub id: &'static str,
    /// Shown in tables: arm + gripper.
    pub title: &'static str,
    pub joints: &'static [&'static str],
    pub actuators: &'static [&'static str],
    /// Position-servo gains (kp) of the actuators, for the gravity feed-forward in `ctrl`.
    pub kp: &'static [f64],
    /// The start configuration (rad): the model file's "home" keyframe.
    pub home_q: &'static [f64],
    pub pinch_site: &'static str,
    pub gripper_actuator: &'static str,
    /// The gripper joint whose position says how far it has closed, and its values open and closed.
    pub gripper_joint: &'static str,
    pub gripper_joint_open: f64,
    pub gripper_joint_closed: f64,
    /// Actuator controls of the open and the fully closed gripper.
    pub gripper_ctrl_open: f64,
    pub gripper_ctrl_closed: f64,
    /// Widest opening between the pads (m).
    pub max_opening_m: f64,
    /// The two bodies whose geoms touch what the gripper holds (left, right).
    pub pads: [&'static str; 2],
    /// Body at the root of the robot's tree.
    pub base_body: &'static str,
}

impl ArmSpec {
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    pub fn home(&self) -> ArmQ {
        ArmQ::from_slice(self.home_q)
    }

    /// The actuator control for a closing command `close` (0 open … 1 fully closed).
    pub fn gripper_ctrl(&self, close: f64) -> f64 {
        let c = close.clamp(0.0, 1.0);
        self.gripper_ctrl_open + (self.gripper_ctrl_closed - self.gripper_ctrl_open) * c
    }

    /// The closing command (0 open … 1 fully closed) an actuator control stands for.
    pub fn gripper_close_of_ctrl(&self, ctrl: f64) -> f64 {
        ((ctrl - self.gripper_ctrl_open) / (self.gripper_ctrl_closed - self.gripper_ctrl_open)).clamp(0.0, 1.0)
    }

    /// How far the gripper has closed (0 open … 1 closed) from its joint's position.
    pub fn gripper_closed_fraction(&self, joint_pos: f64) -> f64 {
        ((joint_pos - self.gripper_joint_open) / (self.gripper_joint_closed - self.gripper_joint_open)).clamp(0.0, 1.0)
    }
}

/// Names in the composed UR5e model (kept as constants: the daemon's envelope and tests use them).
pub const ARM_JOINTS: [&str; 6] =
    ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"];
/// The Menagerie "home" keyframe of the UR5e (rad), with the file's own rounded numbers.
#[allow(clippy::approx_constant)]
pub const HOME_Q: [f64; 6] = [-1.5708, -1.5708, 1.5708, -1.5708, -1.5708, 0.0];
/// Driver joint range of the 2F-85 (rad): 0 open, 0.8 closed.
pub const GRIPPER_DRIVER_MAX_RAD: f64 = 0.8;

pub static UR5E: ArmSpec = ArmSpec {
    id: "ur5e",
    title: "UR5e + Robotiq 2F-85",
    joints: &ARM_JOINTS,
    actuators: &["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"],
    kp: &[2000.0, 2000.0, 2000.0, 500.0, 500.0, 500.0],
    home_q: &HOME_Q,
    pinch_site: "g_pinch",
    gripper_actuator: "g_fingers_actuator",
    gripper_joint: "g_right_driver_joint",
    gripper_joint_open: 0.0,
    gripper_joint_closed: GRIPPER_DRIVER_MAX_RAD,
    gripper_ctrl_open: 0.0,
    gripper_ctrl_closed: 255.0,
    max_opening_m: 0.085,
    pads: ["g_left_pad", "g_right_pad"],
    base_body: "base",
};

/// The FR3's joints carry the file's own names (`fr3_joint1` …); its servos are named like them.
pub static FR3: ArmSpec = ArmSpec {
    id: "fr3",
    title: "Franka FR3 + Franka Hand",
    joints: &["fr3_joint1", "fr3_joint2", "fr3_joint3", "fr3_joint4", "fr3_joint5", "fr3_joint6", "fr3_joint7"],
    actuators: &["fr3_joint1", "fr3_joint2", "fr3_joint3", "fr3_joint4", "fr3_joint5", "fr3_joint6", "fr3_joint7"],
    kp: &[4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0],
    #[allow(clippy::approx_constant)]
    home_q: &[0.0, 0.0, 0.0, -1.57079, 0.0, 1.57079, -0.7853],
    pinch_site: "pinch",
    gripper_actuator: "hand",
    gripper_joint: "finger_joint1",
    gripper_joint_open: 0.04,
    gripper_joint_closed: 0.0,
    // The hand's actuator drives the finger opening: its control 255 is wide open, 0 closed.
    gripper_ctrl_open: 255.0,
    gripper_ctrl_closed: 0.0,
    max_opening_m: 0.08,
    pads: ["left_finger", "right_finger"],
    base_body: "base",
};

fn raap_home() -> Result<PathBuf> {
    raap_cli::find_raap_home().map_err(|cwd| SimError::NoHome(format!("searched above {}", cwd.display())))
}

/// The robot's base frame in world: the frame the UR controller reports tool poses in (UR's DH `base`), which
/// DROID's `cartesian_position` and camera extrinsics are written in. It is the world frame itself: the UR5e DH
/// chain's flange matches MuJoCo's `attachment_site` in world coordinates (`executor/tests/ur5e_dh_vs_mujoco.rs`).
/// Not to be confused with the Menagerie `base` *body*, UR's `base_link` mesh frame, turned half a turn about z
/// ([`world_from_base_link`]) as in UR's own description (`base_link` → `base` is Rz(π)). The FR3's `link0`
/// sits at the origin unturned, so its base frame is the world frame too.
pub fn world_from_base() -> nalgebra::Isometry3<f64> {
    nalgebra::Isometry3::identity()
}

/// Pose of the Menagerie UR5e `base` body (UR's `base_link`, the mesh frame) in world: `quat="0 0 0 -1"`, half a
/// turn about z, at the origin.
pub fn world_from_base_link() -> nalgebra::Isometry3<f64> {
    nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::identity(),
        nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), std::f64::consts::PI),
    )
}

/// Where the robot files are, and which arm they build.
#[derive(Debug, Clone)]
pub struct RobotFiles {
    pub arm: Arm,
    pub ur5e_xml: PathBuf,
    pub gripper_xml: PathBuf,
    pub fr3_xml: PathBuf,
}

impl RobotFiles {
    /// The UR5e + 2F-85 files from `$RAAP_SIM_ROBOTS` (a folder holding `universal_robots_ur5e/`,
    /// `robotiq_2f85/` and `franka_fr3/`), else `<raap home>/robots`, the home found by
    /// `raap_cli::find_raap_home` (`$RAAP_HOME`, else the nearest `.raap/` above the working directory or the
    /// executable); repeated here so this crate does not pull in the model layer (ONNX Runtime, candle) for
    /// one path.
    pub fn locate() -> Result<Self> {
        Self::locate_arm(Arm::Ur5e)
    }

    /// As [`RobotFiles::locate`], for `arm`.
    pub fn locate_arm(arm: Arm) -> Result<Self> {
        let dir = match std::env::var_os("RAAP_SIM_ROBOTS") {
            Some(d) => PathBuf::from(d),
            None => raap_home()?.join("robots"),
        };
        Self::in_dir(&dir, arm)
    }

    pub fn in_dir(dir: &Path, arm: Arm) -> Result<Self> {
        let files = RobotFiles {
            arm,
            ur5e_xml: dir.join("universal_robots_ur5e/ur5e.xml"),
            gripper_xml: dir.join("robotiq_2f85/2f85.xml"),
            fr3_xml: dir.join("franka_fr3/fr3.xml"),
        };
        let needed: Vec<&PathBuf> = match arm {
            Arm::Ur5e => vec![&files.ur5e_xml, &files.gripper_xml],
            Arm::Fr3 => vec![&files.fr3_xml],
        };
        for p in needed {
            if !p.is_file() {
                return Err(SimError::RobotModel { path: p.clone(), what: "file not found".into() });
            }
        }
        Ok(files)
    }

    pub fn spec(&self) -> &'static ArmSpec {
        self.arm.spec()
    }

    /// The arm + gripper MJCF with `extra_head` inserted right after `<mujoco>`, `extra_assets` inside
    /// `<asset>`, `extra_world` inside `<worldbody>` and `extra_tail` before `</mujoco>`.
    pub fn compose(&self, extra_head: &str, extra_assets: &str, extra_world: &str, extra_tail: &str) -> Result<String> {
        match self.arm {
            Arm::Ur5e => compose::ur5e(self, extra_head, extra_assets, extra_world, extra_tail),
            Arm::Fr3 => compose::fr3(self, extra_head, extra_assets, extra_world, extra_tail),
        }
    }
}
