//! A DROID episode as plain data: what both writers take (the simulation benchmark records into it) and
//! what the RLDS reader decodes into. One step per 15 Hz control tick.

use image::RgbImage;
use raap_schemas::Intrinsics;

/// DROID's control rate.
pub const DROID_FPS: f64 = 15.0;

#[derive(Debug, Clone)]
pub struct DroidStep {
    /// Exterior camera 1, left eye (RLDS: 320×180; raw MP4: 1280×720 in the real data, any size here).
    pub exterior_image_1: RgbImage,
    /// Exterior camera 2; writers store a black frame of camera 1's size when absent.
    pub exterior_image_2: Option<RgbImage>,
    /// Wrist camera; writers store a black frame when absent.
    pub wrist_image: Option<RgbImage>,
    /// End effector in the robot base frame: xyz (m) + Euler xyz (rad, scipy extrinsic "xyz").
    pub cartesian_position: [f64; 6],
    /// 0 = open … 1 = closed.
    pub gripper_position: f64,
    /// rad.
    pub joint_position: [f64; 7],
}

/// Time as the raw release's folder name spells it (`Fri_Jul__7_09:42:23_2023`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordedAt {
    pub year: i32,
    pub month: u32,
    pub day: u32,
    pub hour: u32,
    pub minute: u32,
    pub second: u32,
}

impl RecordedAt {
    /// `YYYY-MM-DD`, the raw release's date folder.
    pub fn date(&self) -> String {
        format!("{:04}-{:02}-{:02}", self.year, self.month, self.day)
    }

    /// C `ctime` layout with spaces turned into underscores, as DROID names its episode folders.
    pub fn folder_name(&self) -> String {
        const DAYS: [&str; 7] = ["Sun", "Mon", "Tue", "Wed", "Thu", "Fri", "Sat"];
        const MONTHS: [&str; 12] = ["Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec"];
        let weekday = DAYS[weekday_sunday0(self.year, self.month, self.day)];
        let month = MONTHS[(self.month.clamp(1, 12) - 1) as usize];
        format!(
            "{weekday}_{month}_{:>2}_{:02}:{:02}:{:02}_{}",
            self.day, self.hour, self.minute, self.second, self.year
        )
        .replace(' ', "_")
    }
}

/// Sakamoto's day-of-week (0 = Sunday), Gregorian calendar.
fn weekday_sunday0(year: i32, month: u32, day: u32) -> usize {
    const T: [i32; 12] = [0, 3, 2, 5, 0, 3, 5, 1, 4, 6, 2, 4];
    let y = if month < 3 { year - 1 } else { year };
    let m = month.clamp(1, 12) as usize;
    ((y + y / 4 - y / 100 + y / 400 + T[m - 1] + day as i32).rem_euclid(7)) as usize
}

#[derive(Debug, Clone)]
pub struct DroidEpisode {
    pub steps: Vec<DroidStep>,
    pub language_instruction: String,
    pub language_instruction_2: String,
    pub language_instruction_3: String,
    /// `world_from_camera` of each camera's left eye: xyz (m) + rotation in the convention the reader is told
    /// (default Euler xyz).
    pub extrinsics_exterior_1: [f64; 6],
    pub extrinsics_exterior_2: [f64; 6],
    pub extrinsics_wrist: [f64; 6],
    /// Intrinsics of exterior camera 1 at its image size; the raw writer stores them in `intrinsics.json`
    /// beside the metadata (the real release has none; readers fall back to the ZED 2 values).
    pub intrinsics_exterior_1: Option<Intrinsics>,
    pub lab: String,
    pub building: String,
    pub collector_id: String,
    pub recorded_at: RecordedAt,
    pub success: bool,
    pub ext1_cam_serial: String,
    pub ext2_cam_serial: String,
    pub wrist_cam_serial: String,
}

impl DroidEpisode {
    /// An episode with DROID-like defaults for everything but the steps and the instruction.
    pub fn new(steps: Vec<DroidStep>, instruction: impl Into<String>) -> Self {
        Self {
            steps,
            language_instruction: instruction.into(),
            language_instruction_2: String::new(),
            language_instruction_3: String::new(),
            extrinsics_exterior_1: [0.0; 6],
            extrinsics_exterior_2: [0.0; 6],
            extrinsics_wrist: [0.0; 6],
            intrinsics_exterior_1: None,
            lab: "RAAP".into(),
            building: "sim".into(),
            collector_id: "raap0001".into(),
            recorded_at: RecordedAt { year: 2023, month: 7, day: 7, hour: 9, minute: 42, second: 23 },
            success: true,
            ext1_cam_serial: "20521388".into(),
            ext2_cam_serial: "24400334".into(),
            wrist_cam_serial: "13062452".into(),
        }
    }

    /// `<LAB>/{success,failure}/<YYYY-MM-DD>/<Ddd_Mmm_D_HH:MM:SS_YYYY>`: the raw release's episode folder,
    /// also what RLDS's `recording_folderpath` ends with.
    pub fn relative_folder(&self) -> String {
        let outcome = if self.success { "success" } else { "failure" };
        format!("{}/{outcome}/{}/{}", self.lab, self.recorded_at.date(), self.recorded_at.folder_name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folder_name_matches_droid_spelling() {
        let at = RecordedAt { year: 2023, month: 7, day: 7, hour: 9, minute: 42, second: 23 };
        assert_eq!(at.folder_name(), "Fri_Jul__7_09:42:23_2023");
        let at = RecordedAt { year: 2024, month: 2, day: 29, hour: 23, minute: 5, second: 0 };
        assert_eq!(at.folder_name(), "Thu_Feb_29_23:05:00_2024");
        assert_eq!(at.date(), "2024-02-29");
    }
}
