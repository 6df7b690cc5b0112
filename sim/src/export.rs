//! Writers into the real datasets' layouts through `raap-formats` (one definition of the keys, shared
//! with the ingest readers):
//! - `droid_rlds/`: TFDS TFRecord shards + `features.json` + `dataset_info.json` (one Example per episode);
//! - `droid_raw/1.0.1/<LAB>/success/<date>/<time>/`: metadata JSON, `trajectory.h5`, MP4s;
//! - `hoi4d/ZY2021080000<cam>/H1/C<c>/N<seed+1>/S1/s01/T1/`: RGB MP4, 16-bit depth AVI, `2Dseg` masks
//!   (1 = object, 2 = "Right Hand" = the robot), `color.json`, `intrin.npy` — pick-ups of HOI4D categories
//!   (mug C2, bottle C5, bowl C7, kettle C12) only; other tasks are not HOI4D data and are skipped.
//!
//! DROID poses are in the robot base frame (the controller's, UR's DH `base`, = world here; not the Menagerie
//! `base` body, see [`crate::robot::world_from_base`]), rotations as Euler xyz. The 6-joint UR5e fills DROID's 7 joint slots with a trailing 0 (`ArmQ::droid_slots`).

use crate::demo::Episode;
use crate::error::Result;
use crate::generate::Layout;
use crate::gt::GroundTruth;
use std::path::Path;

#[cfg(feature = "formats")]
mod imp {
    use super::*;
    use crate::error::SimError;
    use crate::robot::world_from_base;
    use crate::task::Task;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    use raap_formats::droid::pose::pose6_from_isometry;
    use raap_formats::droid::{DroidEpisode, DroidStep, RecordedAt, RotationConvention};
    use raap_formats::hoi4d::{ActionEvent, Hoi4dSequence, SequenceId};
    use std::path::PathBuf;

    fn fmt_err(e: raap_formats::FormatError) -> SimError {
        SimError::Other(format!("writing dataset layout: {e}"))
    }

    /// The DROID view of an episode (robot base frame).
    pub fn droid_episode(ep: &Episode) -> DroidEpisode {
        let base_from_world = world_from_base().inverse();
        let steps = ep
            .states
            .iter()
            .zip(&ep.frames)
            .map(|(s, f)| {
                let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    s.ee_quat_wxyz[0],
                    s.ee_quat_wxyz[1],
                    s.ee_quat_wxyz[2],
                    s.ee_quat_wxyz[3],
                ));
                let ee = Isometry3::from_parts(Translation3::from(Vector3::from(s.ee_pos_m)), q);
                let j = s.joint_position_rad;
                DroidStep {
                    exterior_image_1: f.rgb.clone(),
                    exterior_image_2: None,
                    wrist_image: None,
                    cartesian_position: pose6_from_isometry(&(base_from_world * ee), RotationConvention::EulerXyz),
                    gripper_position: s.gripper_position,
                    joint_position: j.droid_slots(),
                }
            })
            .collect();
        let task = ep.spec.task;
        let mut d = DroidEpisode::new(steps, task.instruction());
        let cam = &ep.camera;
        let world_from_camera = Isometry3::from_parts(
            Translation3::from(cam.center_m),
            UnitQuaternion::from_rotation_matrix(&cam.world_from_camera_rot),
        );
        d.extrinsics_exterior_1 =
            pose6_from_isometry(&(base_from_world * world_from_camera), RotationConvention::EulerXyz);
        d.intrinsics_exterior_1 = Some(cam.intrinsics);
        // A unique, deterministic "recording time" per (task, seed): DROID names episode folders by it.
        let ti = Task::ALL.iter().position(|t| *t == task).unwrap_or(0) as u32;
        let s = ep.spec.seed;
        d.recorded_at = RecordedAt {
            year: 2023,
            month: 7,
            day: 1 + ti,
            hour: ((s / 3600) % 24) as u32,
            minute: ((s / 60) % 60) as u32,
            second: (s % 60) as u32,
        };
        d
    }

    fn hoi4d_category(task: Task) -> Option<u32> {
        match task {
            Task::PickupMug => Some(2),
            Task::PickupBottle => Some(5),
            Task::PickupBowl => Some(7),
            Task::PickupKettle => Some(12),
            _ => None,
        }
    }

    /// The HOI4D view of a pick-up episode, `None` for tasks outside HOI4D's categories.
    pub fn hoi4d_sequence(ep: &Episode) -> Option<Hoi4dSequence> {
        let task = ep.spec.task;
        let c = hoi4d_category(task)?;
        let name = raap_formats::hoi4d::category_name(c)?;
        let id = SequenceId::new(
            crate::scene::camera_number(ep.spec.camera.fovy_deg),
            1,
            c,
            ep.spec.seed as u32 + 1,
            1,
            1,
            1,
        );
        let rgb = ep.frames.iter().map(|f| f.rgb.clone()).collect();
        let mut seq = Hoi4dSequence::new(id, &[name, "Right Hand"], "Pick and place", crate::demo::FPS, rgb);
        seq.depth_mm = ep.frames.iter().map(|f| f.depth_mm_u16()).collect();
        seq.masks = ep.labels.clone();
        let t_contact = ep.states.get(ep.contact_frame).map_or(0.0, |s| s.t_s);
        let t_grasp = crate::demo::REACH_S + crate::demo::APPROACH_S;
        let t_end = ep.frames.len() as f64 / crate::demo::FPS;
        seq.events = vec![
            ActionEvent { event: "Reachout".into(), start_s: 0.0, end_s: t_grasp },
            ActionEvent { event: "Grasp".into(), start_s: t_grasp, end_s: t_contact },
            ActionEvent { event: "Pickup".into(), start_s: t_contact, end_s: t_end },
        ];
        seq.camera_matrix = Some(ep.camera.k_matrix());
        Some(seq)
    }

    pub struct Sinks {
        rlds: Option<raap_formats::droid::rlds::RldsWriter>,
        raw_root: Option<PathBuf>,
        hoi4d_root: Option<PathBuf>,
    }

    impl Sinks {
        pub fn open(out: &Path, layouts: &[Layout]) -> Result<Self> {
            let rlds = if layouts.contains(&Layout::DroidRlds) {
                Some(raap_formats::droid::rlds::RldsWriter::create(&out.join("droid_rlds"), 16).map_err(fmt_err)?)
            } else {
                None
            };
            Ok(Sinks {
                rlds,
                raw_root: layouts.contains(&Layout::DroidRaw).then(|| out.join("droid_raw/1.0.1")),
                hoi4d_root: layouts.contains(&Layout::Hoi4d).then(|| out.join("hoi4d")),
            })
        }

        pub fn write(&mut self, ep: &Episode, _gt: &GroundTruth) -> Result<()> {
            if self.rlds.is_some() || self.raw_root.is_some() {
                let d = droid_episode(ep);
                if let Some(w) = &mut self.rlds {
                    w.write_episode(&d).map_err(fmt_err)?;
                }
                if let Some(root) = &self.raw_root {
                    raap_formats::droid::raw::write_raw_episode(root, &d).map_err(fmt_err)?;
                }
            }
            if let Some(root) = &self.hoi4d_root {
                match hoi4d_sequence(ep) {
                    Some(seq) => {
                        seq.write(root).map_err(fmt_err)?;
                    }
                    None => tracing::debug!(task = ep.spec.task.id(), "not a HOI4D category; no HOI4D sequence"),
                }
            }
            Ok(())
        }

        pub fn finish(self) -> Result<()> {
            if let Some(w) = self.rlds {
                w.finish().map_err(fmt_err)?;
            }
            Ok(())
        }
    }
}

#[cfg(feature = "formats")]
pub use imp::{Sinks, droid_episode, hoi4d_sequence};

#[cfg(not(feature = "formats"))]
pub struct Sinks {}

#[cfg(not(feature = "formats"))]
impl Sinks {
    pub fn open(_out: &Path, layouts: &[Layout]) -> Result<Self> {
        if let Some(l) = layouts.iter().find(|l| **l != Layout::Gt) {
            return Err(crate::SimError::Other(format!("layout {l:?} needs the `formats` feature")));
        }
        Ok(Sinks {})
    }
    pub fn write(&mut self, _ep: &Episode, _gt: &GroundTruth) -> Result<()> {
        Ok(())
    }
    pub fn finish(self) -> Result<()> {
        Ok(())
    }
}
