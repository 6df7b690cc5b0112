//! The UR5e with the Robotiq 2F-85 on its flange, composed as MJCF text around the installed Menagerie files.
//!
//! MJCF `<attach>` can only hang a model below a body of the file being parsed, so the UR5e file is read as
//! text and the gripper is attached inside `wrist_3_link` at the pose of `attachment_site`. Everything the
//! gripper brings gets the prefix `g_` (bodies `g_base`, site `g_pinch`, actuator `g_fingers_actuator`).

use crate::error::{Result, SimError};
use std::path::{Path, PathBuf};

/// Names in the composed model.
pub const ARM_JOINTS: [&str; 6] =
    ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"];
pub const ARM_ACTUATORS: [&str; 6] = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"];
/// Position-servo gains of the Menagerie UR5e actuators (kp), used for gravity compensation in `ctrl`.
pub const ARM_KP: [f64; 6] = [2000.0, 2000.0, 2000.0, 500.0, 500.0, 500.0];
pub const PINCH_SITE: &str = "g_pinch";
pub const GRIPPER_ACTUATOR: &str = "g_fingers_actuator";
pub const GRIPPER_DRIVER_JOINT: &str = "g_right_driver_joint";
/// Driver joint range of the 2F-85 (rad): 0 open, 0.8 closed.
pub const GRIPPER_DRIVER_MAX_RAD: f64 = 0.8;
/// Gripper bodies, for excluding contacts or finding the hand.
pub const GRIPPER_BASE_BODY: &str = "g_base";
/// The Menagerie "home" keyframe of the UR5e (rad), with the file's own rounded numbers.
#[allow(clippy::approx_constant)]
pub const HOME_Q: [f64; 6] = [-1.5708, -1.5708, 1.5708, -1.5708, -1.5708, 0.0];

fn raap_home() -> Result<PathBuf> {
    raap_cli::find_raap_home().map_err(|cwd| SimError::NoHome(format!("searched above {}", cwd.display())))
}

/// The robot's base frame in world: the frame the UR controller reports tool poses in (UR's DH `base`), which
/// DROID's `cartesian_position` and camera extrinsics are written in. It is the world frame itself: the UR5e DH
/// chain's flange matches MuJoCo's `attachment_site` in world coordinates (`executor/tests/ur5e_dh_vs_mujoco.rs`).
/// Not to be confused with the Menagerie `base` *body*, UR's `base_link` mesh frame, turned half a turn about z
/// ([`world_from_base_link`]) as in UR's own description (`base_link` → `base` is Rz(π)).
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

/// Where the robot files are.
#[derive(Debug, Clone)]
pub struct RobotFiles {
    pub ur5e_xml: PathBuf,
    pub gripper_xml: PathBuf,
}

impl RobotFiles {
    /// `$RAAP_SIM_ROBOTS` (a folder holding `universal_robots_ur5e/` and `robotiq_2f85/`), else
    /// `<raap home>/robots`, the home found by `raap_cli::find_raap_home` (`$RAAP_HOME`, else the
    /// nearest `.raap/` above the working directory or the executable); repeated here so this crate does not
    /// pull in the model layer (ONNX Runtime, candle) for one path.
    pub fn locate() -> Result<Self> {
        let dir = match std::env::var_os("RAAP_SIM_ROBOTS") {
            Some(d) => PathBuf::from(d),
            None => raap_home()?.join("robots"),
        };
        Self::in_dir(&dir)
    }

    pub fn in_dir(dir: &Path) -> Result<Self> {
        let files = RobotFiles {
            ur5e_xml: dir.join("universal_robots_ur5e/ur5e.xml"),
            gripper_xml: dir.join("robotiq_2f85/2f85.xml"),
        };
        for p in [&files.ur5e_xml, &files.gripper_xml] {
            if !p.is_file() {
                return Err(SimError::RobotModel { path: p.clone(), what: "file not found".into() });
            }
        }
        Ok(files)
    }

    /// The UR5e+2F-85 MJCF with `extra_head` inserted right after `<mujoco>`, `extra_assets` inside
    /// `<asset>`, `extra_world` inside `<worldbody>` and `extra_tail` before `</mujoco>`.
    pub fn compose(&self, extra_head: &str, extra_assets: &str, extra_world: &str, extra_tail: &str) -> Result<String> {
        let path = &self.ur5e_xml;
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Io { path: path.clone(), source: e })?;
        let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
        let ur_dir = abs(path.parent().unwrap_or(Path::new(".")));
        let gripper = abs(&self.gripper_xml);
        let mut s = text;
        let mut edit = |from: &str, to: &str| -> Result<()> {
            if s.matches(from).count() != 1 {
                return Err(SimError::RobotModel {
                    path: path.clone(),
                    what: format!("expected exactly one {from:?} (a different Menagerie version?)"),
                });
            }
            s = s.replacen(from, to, 1);
            Ok(())
        };
        edit("meshdir=\"assets\"", &format!("meshdir=\"{}\"", ur_dir.join("assets").display()))?;
        edit(
            "<site name=\"attachment_site\" pos=\"0 0.1 0\" quat=\"-1 1 0 0\"/>",
            "<site name=\"attachment_site\" pos=\"0 0.1 0\" quat=\"-1 1 0 0\"/>\n\
             <body name=\"tool\" pos=\"0 0.1 0\" quat=\"-1 1 0 0\"><attach model=\"gripper\" body=\"base_mount\" prefix=\"g_\"/></body>",
        )?;
        edit(
            "<asset>",
            &format!("<asset>\n    <model name=\"gripper\" file=\"{}\"/>\n{extra_assets}", gripper.display()),
        )?;
        edit("<worldbody>", &format!("<worldbody>\n{extra_world}"))?;
        edit("<mujoco model=\"ur5e\">", &format!("<mujoco model=\"raap_sim\">\n{extra_head}"))?;
        // Our own lights and keyframes replace the file's (its keyframe has only the arm's 6 values).
        let light_start = s.find("<light name=\"spotlight\"");
        if let Some(i) = light_start {
            let end = s[i..].find("/>").map(|j| i + j + 2).unwrap_or(i);
            s.replace_range(i..end, "");
        }
        if let (Some(i), Some(j)) = (s.find("<keyframe>"), s.find("</keyframe>")) {
            s.replace_range(i..j + "</keyframe>".len(), "");
        }
        let end = s
            .rfind("</mujoco>")
            .ok_or_else(|| SimError::RobotModel { path: path.clone(), what: "no closing </mujoco>".into() })?;
        s.insert_str(end, extra_tail);
        Ok(s)
    }
}
