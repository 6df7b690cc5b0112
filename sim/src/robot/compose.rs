//! The MJCF text of each arm + gripper with the scene's head, assets, world and tail spliced in. Each model
//! file is edited as text at exact anchors, so a different upstream version fails loudly instead of
//! composing something else.

use super::RobotFiles;
use crate::error::{Result, SimError};
use std::path::Path;

fn abs(p: &Path) -> std::path::PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Replaces the one occurrence of `from`, or says which anchor the file lacks.
struct Editor<'a> {
    path: &'a Path,
    s: String,
}

impl Editor<'_> {
    fn edit(&mut self, from: &str, to: &str) -> Result<()> {
        if self.s.matches(from).count() != 1 {
            return Err(SimError::RobotModel {
                path: self.path.to_path_buf(),
                what: format!("expected exactly one {from:?} (a different model version?)"),
            });
        }
        self.s = self.s.replacen(from, to, 1);
        Ok(())
    }

    /// Our own lights and keyframes replace the file's (its keyframe holds only the robot's values).
    fn drop_keyframes_and_lights(&mut self) {
        if let Some(i) = self.s.find("<light name=\"spotlight\"") {
            let end = self.s[i..].find("/>").map(|j| i + j + 2).unwrap_or(i);
            self.s.replace_range(i..end, "");
        }
        if let (Some(i), Some(j)) = (self.s.find("<keyframe>"), self.s.find("</keyframe>")) {
            self.s.replace_range(i..j + "</keyframe>".len(), "");
        }
    }

    fn finish(mut self, extra_tail: &str) -> Result<String> {
        let end = self.s.rfind("</mujoco>").ok_or_else(|| SimError::RobotModel {
            path: self.path.to_path_buf(),
            what: "no closing </mujoco>".into(),
        })?;
        self.s.insert_str(end, extra_tail);
        Ok(self.s)
    }
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| SimError::Io { path: path.to_path_buf(), source: e })
}

/// MJCF `<attach>` can only hang a model below a body of the file being parsed, so the UR5e file is read as
/// text and the gripper is attached inside `wrist_3_link` at the pose of `attachment_site`. Everything the
/// gripper brings gets the prefix `g_` (bodies `g_base`, site `g_pinch`, actuator `g_fingers_actuator`).
pub(super) fn ur5e(files: &RobotFiles, head: &str, assets: &str, world: &str, tail: &str) -> Result<String> {
    let path = &files.ur5e_xml;
    let ur_dir = abs(path.parent().unwrap_or(Path::new(".")));
    let gripper = abs(&files.gripper_xml);
    let mut e = Editor { path, s: read(path)? };
    e.edit("meshdir=\"assets\"", &format!("meshdir=\"{}\"", ur_dir.join("assets").display()))?;
    e.edit(
        "<site name=\"attachment_site\" pos=\"0 0.1 0\" quat=\"-1 1 0 0\"/>",
        "<site name=\"attachment_site\" pos=\"0 0.1 0\" quat=\"-1 1 0 0\"/>\n\
         <body name=\"tool\" pos=\"0 0.1 0\" quat=\"-1 1 0 0\"><attach model=\"gripper\" body=\"base_mount\" prefix=\"g_\"/></body>",
    )?;
    e.edit("<asset>", &format!("<asset>\n    <model name=\"gripper\" file=\"{}\"/>\n{assets}", gripper.display()))?;
    e.edit("<worldbody>", &format!("<worldbody>\n{world}"))?;
    e.edit("<mujoco model=\"ur5e\">", &format!("<mujoco model=\"raap_sim\">\n{head}"))?;
    e.drop_keyframes_and_lights();
    e.finish(tail)
}

/// The Franka Hand's actuator as raap drives it: Menagerie's is a 100 N/m spring on the finger opening (a
/// closed command squeezes a 3 cm part with 1.5 N), too weak to lift a mug. This one is force-limited like
/// the real hand (70 N continuous grasp force): `force = 0.549 ctrl − 100 − 1000 opening − 20 velocity` on
/// the opening tendon, clamped to ±140 N — control 255 holds it open at 4 cm per finger, control 0 squeezes
/// a 1–4 cm part with 55–70 N per finger.
const FR3_HAND_ACTUATOR: &str = r#"<general class="fr3" name="hand" tendon="split" forcerange="-140 140" ctrlrange="0 255"
                 gainprm="0.54902 0 0" biasprm="-100 -1000 -20"/>"#;

/// The FR3 file already carries the hand (`franky-sim`'s `assets/fr3.xml`, Menagerie's FR3 with the Panda
/// hand): its `meshdir` names `assets` while the meshes sit in `meshes/`; the pinch site is added at the
/// Franka TCP, 0.1034 m from the flange along the hand's z (the pads' centres), closing along its y.
pub(super) fn fr3(files: &RobotFiles, head: &str, assets: &str, world: &str, tail: &str) -> Result<String> {
    let path = &files.fr3_xml;
    let dir = abs(path.parent().unwrap_or(Path::new(".")));
    let mut e = Editor { path, s: read(path)? };
    e.edit("meshdir=\"assets\"", &format!("meshdir=\"{}\"", dir.join("meshes").display()))?;
    e.edit(
        "<body name=\"hand\" pos=\"0 0 0.107\" quat=\"0.9238795 0 0 -0.3826834\">",
        "<body name=\"hand\" pos=\"0 0 0.107\" quat=\"0.9238795 0 0 -0.3826834\">\n\
         <site name=\"pinch\" pos=\"0 0 0.1034\" size=\"0.005\" group=\"5\"/>",
    )?;
    e.edit(
        "<general class=\"fr3\" name=\"hand\" tendon=\"split\" forcerange=\"-140 140\" ctrlrange=\"0 255\"\n                 gainprm=\"0.01568627451 0 0\" biasprm=\"0 -100 -10\"/>",
        FR3_HAND_ACTUATOR,
    )?;
    e.edit("<asset>", &format!("<asset>\n{assets}"))?;
    e.edit("<worldbody>", &format!("<worldbody>\n{world}"))?;
    e.edit("<mujoco model=\"fr3\">", &format!("<mujoco model=\"raap_sim\">\n{head}"))?;
    e.drop_keyframes_and_lights();
    e.finish(tail)
}
