//! Writes a sequence in the release layout (fixtures, and the simulation benchmark's recordings):
//! H.264 `image.mp4`, FFV1 16-bit `depth_video.avi`, VOC-coloured `2Dseg` PNGs, `color.json` in either
//! schema, `objpose` JSONs, `intrin.npy`, hand-pose pickles, and the two definitions CSVs (merged with
//! those already under the root). Every file is written atomically; `color.json` goes last, so a
//! sequence folder without it is one whose writing did not finish.

use std::path::{Path, PathBuf};

use image::{GrayImage, RgbImage};

use super::action::{ActionAnnotation, ActionEvent, ActionSchema, write_action};
use super::defs::{CategoryRow, Definitions, category_name};
use super::handpose::{Hand, write_handpose};
use super::layout::{
    ACTION_JSON, CAMERA_PARAMS_DIR, DEFINITIONS_DIR, DEPTH_VIDEO, LABEL_CSV, OBJPOSE_DIR, RGB_VIDEO, SEG_DIR,
    SequenceId,
};
use super::objpose::{ObjPose, ObjPoseStyle, write_objpose};
use super::seg::{mask_path, write_label_png};
use crate::{DepthMm, FormatError, npy, video};

/// One sequence to write. Per-frame vectors are either empty (not written) or one entry per RGB frame.
#[derive(Debug, Clone)]
pub struct Hoi4dSequence {
    pub id: SequenceId,
    /// Names of mask labels 1, 2, … for the category (its `label.csv` row), e.g. `["Bottle", "Right Hand"]`.
    pub labels: Vec<String>,
    /// The task's name (its `task_definitions.csv` cell), e.g. `"Pick and place"`.
    pub task_name: String,
    pub fps: f64,
    pub rgb: Vec<RgbImage>,
    pub depth_mm: Vec<DepthMm>,
    /// Label index per pixel (0 = background).
    pub masks: Vec<GrayImage>,
    /// `2Dseg/<mask_subfolder>/`; the release uses `mask`.
    pub mask_subfolder: String,
    /// Times in seconds; the duration written is `frames / fps`.
    pub events: Vec<ActionEvent>,
    pub action_schema: ActionSchema,
    /// `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`, px; written to `camera_params/<camera>/intrin.npy`.
    pub camera_matrix: Option<[[f64; 3]; 3]>,
    pub objpose: Vec<Vec<ObjPose>>,
    pub objpose_style: ObjPoseStyle,
    /// Right-hand `kps2D` per frame (frame px), written as hand-pose pickles.
    pub right_hand_kps2d: Vec<Vec<[f64; 2]>>,
}

impl Hoi4dSequence {
    /// A sequence with only the required parts; fill in the rest as needed.
    pub fn new(id: SequenceId, labels: &[&str], task_name: &str, fps: f64, rgb: Vec<RgbImage>) -> Self {
        Hoi4dSequence {
            id,
            labels: labels.iter().map(|s| s.to_string()).collect(),
            task_name: task_name.to_string(),
            fps,
            rgb,
            depth_mm: vec![],
            masks: vec![],
            mask_subfolder: "mask".into(),
            events: vec![],
            action_schema: ActionSchema::Events,
            camera_matrix: None,
            objpose: vec![],
            objpose_style: ObjPoseStyle::PlainDataList,
            right_hand_kps2d: vec![],
        }
    }

    /// Writes the sequence under `dataset_root` (the folder holding `ZY…`); returns the sequence folder.
    pub fn write(&self, dataset_root: &Path) -> Result<PathBuf, FormatError> {
        let dir = self.id.dir_under(dataset_root);
        self.validate(&dir)?;
        let c = self.id.category_number();
        let mkdir = |p: &Path| std::fs::create_dir_all(p).map_err(|e| FormatError::io(p, e));

        // Definitions first: a conflict with sequences already written must stop before any file lands.
        let defs_dir = dataset_root.join(DEFINITIONS_DIR);
        let mut defs =
            if defs_dir.join(LABEL_CSV).is_file() { Definitions::load(&defs_dir)? } else { Definitions::default() };
        let row = CategoryRow {
            name: category_name(c).unwrap_or_default().to_string(),
            entries: self.labels.iter().map(|l| Some(l.clone())).collect(),
        };
        defs.merge(c, &row, self.id.task_number(), &self.task_name)
            .map_err(|reason| FormatError::layout(&defs_dir, reason))?;
        if let Some(k) = &self.camera_matrix {
            let cam = dataset_root.join(CAMERA_PARAMS_DIR).join(&self.id.camera);
            let path = cam.join("intrin.npy");
            if path.is_file() {
                let old = npy::read_matrix3(&path).map_err(|e| FormatError::layout(&path, e.to_string()))?;
                if old != *k {
                    return Err(FormatError::layout(&path, format!("holds {old:?}, this sequence has {k:?}")));
                }
            } else {
                mkdir(&cam)?;
                npy::write_matrix3(&path, k).map_err(|e| FormatError::layout(&path, e.to_string()))?;
            }
        }
        defs.write(&defs_dir)?;

        let video_err =
            |e: video::VideoError| FormatError::Video { path: e.path().to_path_buf(), reason: e.to_string() };
        mkdir(&dir.join("align_rgb"))?;
        video::write_rgb_mp4(&dir.join(RGB_VIDEO), &self.rgb, self.fps).map_err(video_err)?;
        if !self.depth_mm.is_empty() {
            mkdir(&dir.join("align_depth"))?;
            video::write_gray16_avi(&dir.join(DEPTH_VIDEO), &self.depth_mm, self.fps).map_err(video_err)?;
        }
        if !self.masks.is_empty() {
            let seg = dir.join(SEG_DIR).join(&self.mask_subfolder);
            mkdir(&seg)?;
            for (f, m) in self.masks.iter().enumerate() {
                let p = mask_path(&seg, f);
                write_label_png(&p, m).map_err(|e| FormatError::Image { path: p.clone(), reason: e.to_string() })?;
            }
        }
        if !self.objpose.is_empty() {
            let od = dir.join(OBJPOSE_DIR);
            mkdir(&od)?;
            for (f, poses) in self.objpose.iter().enumerate() {
                write_objpose(&od, f, poses, self.objpose_style).map_err(|e| FormatError::io(&od, e))?;
            }
        }
        for (f, kps) in self.right_hand_kps2d.iter().enumerate() {
            write_handpose(dataset_root, Hand::Right, &self.id, f, kps)
                .map_err(|e| FormatError::io(dataset_root, e))?;
        }
        mkdir(&dir.join("action"))?;
        let action = ActionAnnotation {
            duration_s: self.rgb.len() as f64 / self.fps,
            events: self.events.clone(),
            schema: self.action_schema,
        };
        let ap = dir.join(ACTION_JSON);
        write_action(&ap, &action).map_err(|e| FormatError::io(&ap, e))?;
        Ok(dir)
    }

    fn validate(&self, dir: &Path) -> Result<(), FormatError> {
        let bad = |reason: String| Err(FormatError::layout(dir, reason));
        let c = self.id.category_number();
        if category_name(c).is_none() {
            return bad(format!("unknown category {}", self.id.category));
        }
        let n = self.rgb.len();
        if n == 0 {
            return bad("no RGB frames".into());
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return bad(format!("fps {} is not positive", self.fps));
        }
        for (what, len) in [
            ("depth_mm", self.depth_mm.len()),
            ("masks", self.masks.len()),
            ("objpose", self.objpose.len()),
            ("right_hand_kps2d", self.right_hand_kps2d.len()),
        ] {
            if len != 0 && len != n {
                return bad(format!("{what} has {len} frames, rgb has {n}"));
            }
        }
        if self.labels.is_empty() || self.labels.len() > 255 {
            return bad(format!("{} labels; label.csv needs 1..=255", self.labels.len()));
        }
        if let Some((f, l)) = self
            .masks
            .iter()
            .enumerate()
            .find_map(|(f, m)| m.as_raw().iter().find(|&&l| usize::from(l) > self.labels.len()).map(|l| (f, *l)))
        {
            return bad(format!("mask {f} uses label {l}, only {} are named", self.labels.len()));
        }
        let duration = n as f64 / self.fps;
        if let Some(e) =
            self.events.iter().find(|e| !(0.0 <= e.start_s && e.start_s <= e.end_s && e.end_s <= duration + 1e-9))
        {
            return bad(format!(
                "event {:?} [{}, {}] s lies outside the {duration} s video",
                e.event, e.start_s, e.end_s
            ));
        }
        Ok(())
    }
}
