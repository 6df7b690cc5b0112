//! HOI4D sequence → [`Candidate`]. The rules, in order:
//!
//! 1. **Event.** The manipulation event is the earliest event in `color.json` (by start time) whose name,
//!    lower-cased with non-letters dropped, contains one of [`Hoi4dOptions::manipulation_verbs`]
//!    ("grasp", "pickup", "open", "close", "push", …; "reachout", "stop", "putdown", "release" do not
//!    match). It is extended over the manipulation events that directly follow it (e.g. grasp → pickup →
//!    carry). With fps = frames / duration, the run covers frames `floor(start · fps)` to
//!    `ceil(end · fps) − 1`.
//! 2. **Contact frame.** From the event's start frame, searching forward at most
//!    [`Hoi4dOptions::contact_search_frames`] frames within the event, the first mask in which a hand label
//!    (any label named "… Hand") touches a non-hand label (see [`super::contact`]); frames without a mask
//!    are skipped. The object is the non-hand label with the most pixels within reach of the hand. No
//!    contact there → the sequence is rejected.
//! 3. **Trajectory.** From the contact frame to the end of the event run (at most
//!    [`Hoi4dOptions::max_trajectory_frames`] frames), the contact point carried along by the object:
//!    `contact + (centroid_t − centroid_contact)` of the object mask, or of the hand keypoints' mean where
//!    hand-pose pickles exist for every frame used. The first point is the contact itself. Frame pixels.
//! 4. **The rest.** RGB and depth frames at contact, the object's mask at contact (frame size),
//!    intrinsics from `camera_params/<camera>/intrin.npy` (if found), task = the task definition's name,
//!    object category = the category name.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use image::{GrayImage, Luma, RgbImage, imageops};
use raap_schemas::{Intrinsics, Source};

use super::action::{ActionEvent, read_action};
use super::contact::{Contact, ContactParams, centroid, find_contact};
use super::defs::{Definitions, category_name};
use super::handpose::hand_centre;
use super::layout::{
    ACTION_JSON, CAMERA_PARAMS_DIR, DEFINITIONS_DIR, DEPTH_VIDEO, HAND_POSE_DIR, RGB_VIDEO, SequenceDir,
    find_sequences, find_upwards,
};
use super::seg::{mask_path, read_label_png, seg_subdir};
use crate::{Candidate, EpisodeError, FormatError, npy, video};

/// How sequences are read; `Default` is what the rules above describe.
#[derive(Debug, Clone)]
pub struct Hoi4dOptions {
    /// `definitions/` folder; default: found beside the `ZY…` folders or above them.
    pub definitions_dir: Option<PathBuf>,
    /// `camera_params/` folder; default: found beside the `ZY…` folders or above them.
    pub camera_params_dir: Option<PathBuf>,
    /// `Hand_pose/` folder; default: beside the `ZY…` folders, if present.
    pub hand_pose_dir: Option<PathBuf>,
    /// Use hand keypoints for the trajectory where every frame has them.
    pub use_hand_pose: bool,
    /// Event-name fragments that mark a manipulation (matched lower-case, letters only).
    pub manipulation_verbs: Vec<String>,
    pub contact: ContactParams,
    /// How far past the event's start frame to look for the first contact, frames.
    pub contact_search_frames: usize,
    /// Longest trajectory, frames after contact.
    pub max_trajectory_frames: usize,
    /// Frames the annotation's duration spans; default: the RGB video's frame count (300 in the release).
    pub frames_per_video: Option<usize>,
    /// Treat mask colours outside the category's VOC labels as background instead of rejecting the frame.
    pub lenient_mask_colours: bool,
}

impl Default for Hoi4dOptions {
    fn default() -> Self {
        let verbs = [
            "grasp", "pickup", "pick", "lift", "open", "close", "push", "pull", "rotate", "turn", "fold", "pour",
            "cut", "bind", "clamp", "press", "carry", "takeout", "putin", "throw", "dump",
        ];
        Hoi4dOptions {
            definitions_dir: None,
            camera_params_dir: None,
            hand_pose_dir: None,
            use_hand_pose: true,
            manipulation_verbs: verbs.iter().map(|v| v.to_string()).collect(),
            contact: ContactParams::default(),
            // 1 s at the release's 15 fps.
            contact_search_frames: 15,
            max_trajectory_frames: 30,
            frames_per_video: None,
            lenient_mask_colours: false,
        }
    }
}

/// Every sequence under `root` (or `root` itself) as one candidate each, in id order. Whole-input
/// problems (no sequences, no definitions) fail here; each sequence's problems come back as its item.
pub fn read_candidates(
    root: &Path,
    opts: &Hoi4dOptions,
) -> Result<impl Iterator<Item = Result<Candidate, EpisodeError>> + use<>, FormatError> {
    read_candidates_where(root, opts, &|_| true)
}

/// As [`read_candidates`], for the sequences `keep` accepts (a pipeline's new ones), decided before any of
/// a sequence's files is read.
pub fn read_candidates_where(
    root: &Path,
    opts: &Hoi4dOptions,
    keep: &dyn Fn(&SequenceDir) -> bool,
) -> Result<impl Iterator<Item = Result<Candidate, EpisodeError>> + use<>, FormatError> {
    let seqs: Vec<SequenceDir> = find_sequences(root)?.into_iter().filter(|s| keep(s)).collect();
    let mut defs: HashMap<PathBuf, Arc<Definitions>> = HashMap::new();
    let mut jobs = Vec::with_capacity(seqs.len());
    for seq in seqs {
        let dataset_root = seq.dataset_root();
        let d = match defs.get(&dataset_root) {
            Some(d) => d.clone(),
            None => {
                let dir = match &opts.definitions_dir {
                    Some(d) => d.clone(),
                    None => find_upwards(&dataset_root, DEFINITIONS_DIR, 3).ok_or_else(|| {
                        FormatError::layout(
                            &dataset_root,
                            "no definitions/ (motion segmentation/label.csv, task/task_definitions.csv) here or above",
                        )
                    })?,
                };
                let d = Arc::new(Definitions::load(&dir)?);
                defs.insert(dataset_root, d.clone());
                d
            }
        };
        jobs.push((seq, d));
    }
    let opts = opts.clone();
    Ok(jobs.into_iter().map(move |(seq, d)| read_sequence(&seq, &d, &opts)))
}

/// One sequence → its candidate.
pub fn read_sequence(seq: &SequenceDir, defs: &Definitions, opts: &Hoi4dOptions) -> Result<Candidate, EpisodeError> {
    let dir = seq.dir.display().to_string();
    let c = seq.id.category_number();
    let category = category_name(c).ok_or_else(|| {
        EpisodeError::new(
            &dir,
            "category",
            format!("unknown category {} (HOI4D has C1–C9, C11–C14, C17, C18, C20)", seq.id.category),
        )
    })?;
    let labels = defs
        .labels_of(c)
        .ok_or_else(|| EpisodeError::new(&dir, "label.csv", format!("no row for {}", seq.id.category)))?;
    let task = defs.task_name(c, seq.id.task_number()).ok_or_else(|| {
        EpisodeError::new(&dir, "task_definitions.csv", format!("no task {} for {}", seq.id.task, seq.id.category))
    })?;
    let max_label = u8::try_from(labels.entries.len()).unwrap_or(u8::MAX);
    let named: Vec<(u8, &str)> = (1..=max_label).filter_map(|i| labels.get(u32::from(i)).map(|n| (i, n))).collect();
    let hands: Vec<u8> = named.iter().filter(|(_, n)| n.to_lowercase().contains("hand")).map(|(i, _)| *i).collect();
    let objects: Vec<u8> = named.iter().filter(|(i, _)| !hands.contains(i)).map(|(i, _)| *i).collect();
    if hands.is_empty() || objects.is_empty() {
        return Err(EpisodeError::new(
            &dir,
            "label.csv",
            format!("{} needs a hand label and an object label", seq.id.category),
        ));
    }

    let rgb_path = seq.dir.join(RGB_VIDEO);
    let vid_err = |e: video::VideoError| EpisodeError::new(e.path().display().to_string(), "align_rgb", e.to_string());
    let frames = match opts.frames_per_video {
        Some(n) => n,
        None => match video::probe(&rgb_path).map_err(vid_err)?.frame_count {
            Some(n) => n,
            None => video::count_frames(&rgb_path).map_err(vid_err)?,
        },
    };

    let action_path = seq.dir.join(ACTION_JSON);
    let action = read_action(&action_path)?;
    let (event, end_s) = manipulation_run(&action.events, &opts.manipulation_verbs).ok_or_else(|| {
        let names: Vec<&str> = action.events.iter().map(|e| e.event.as_str()).collect();
        EpisodeError::new(action_path.display().to_string(), "events", format!("no manipulation event among {names:?}"))
    })?;
    let start = action.frame_at(event.start_s, frames);
    let end = action.last_frame_before(end_s, frames).max(start);

    let seg = seg_subdir(&seq.dir).ok_or_else(|| EpisodeError::new(&dir, "2Dseg", "no mask folder with PNGs"))?;
    let read_mask = |f: usize| -> Result<Option<GrayImage>, EpisodeError> {
        let p = mask_path(&seg, f);
        if !p.is_file() {
            return Ok(None);
        }
        read_label_png(&p, max_label, opts.lenient_mask_colours).map(Some)
    };

    // 2. Contact frame.
    let search_end = end.min(start + opts.contact_search_frames);
    let mut found: Option<(usize, GrayImage, Contact)> = None;
    for f in start..=search_end {
        let Some(m) = read_mask(f)? else { continue };
        if let Some(contact) = find_contact(&m, &hands, &objects, &opts.contact) {
            found = Some((f, m, contact));
            break;
        }
    }
    let (contact_frame, contact_mask, contact) = found.ok_or_else(|| {
        EpisodeError::new(
            seg.display().to_string(),
            "2Dseg",
            format!("no hand–object contact in frames {start}..={search_end} (event {:?})", event.event),
        )
    })?;

    // 3. Trajectory, in frame pixels (masks may be smaller than the frame).
    let frame: RgbImage = video::read_rgb_frame(&rgb_path, contact_frame).map_err(vid_err)?;
    let (fw, fh) = frame.dimensions();
    let (mw, mh) = contact_mask.dimensions();
    let scale = [f64::from(fw) / f64::from(mw), f64::from(fh) / f64::from(mh)];
    let traj_end = end.min(contact_frame + opts.max_trajectory_frames);
    let span = TrajectorySpan { from: contact_frame, to: traj_end, scale };
    let trajectory_px = trajectory(seq, opts, &contact_mask, &contact, &span, &read_mask)?;

    // 4. Mask, depth, intrinsics.
    let object_mask = GrayImage::from_fn(mw, mh, |x, y| {
        Luma([if contact_mask.get_pixel(x, y)[0] == contact.object_label { 255 } else { 0 }])
    });
    let mask = if (mw, mh) == (fw, fh) {
        object_mask
    } else {
        imageops::resize(&object_mask, fw, fh, imageops::FilterType::Nearest)
    };

    let depth_path = seq.dir.join(DEPTH_VIDEO);
    let depth_mm = if depth_path.is_file() {
        Some(
            video::read_gray16_frame(&depth_path, contact_frame)
                .map_err(|e| EpisodeError::new(e.path().display().to_string(), "align_depth", e.to_string()))?,
        )
    } else {
        tracing::debug!(path = %depth_path.display(), "no depth video");
        None
    };
    let intrinsics = read_intrinsics(seq, opts, fw, fh)?;

    Ok(Candidate {
        source: Source::Hoi4d,
        episode_id: seq.id.to_string(),
        episode_path: dir,
        task: task.to_string(),
        object_category: Some(category.to_string()),
        frame_index: contact_frame as u32,
        frame,
        depth_mm,
        intrinsics,
        world_from_camera: None,
        trajectory_px,
        mask: Some(mask),
        crop_hint: None,
    })
}

/// The earliest manipulation event and the end time of the run of manipulation events it starts.
fn manipulation_run<'a>(events: &'a [ActionEvent], verbs: &[String]) -> Option<(&'a ActionEvent, f64)> {
    let norm = |s: &str| s.chars().filter(char::is_ascii_alphabetic).collect::<String>().to_ascii_lowercase();
    let verbs: Vec<String> = verbs.iter().map(|v| norm(v)).filter(|v| !v.is_empty()).collect();
    let is_manip = |e: &ActionEvent| {
        let n = norm(&e.event);
        verbs.iter().any(|v| n.contains(v.as_str()))
    };
    let mut sorted: Vec<&ActionEvent> = events.iter().collect();
    sorted.sort_by(|a, b| a.start_s.total_cmp(&b.start_s));
    let first = sorted.iter().position(|e| is_manip(e))?;
    let end_s = sorted[first..].iter().take_while(|e| is_manip(e)).map(|e| e.end_s).fold(f64::MIN, f64::max);
    Some((sorted[first], end_s))
}

/// Frames of the trajectory and the mask-to-frame pixel scale.
struct TrajectorySpan {
    from: usize,
    to: usize,
    scale: [f64; 2],
}

/// Contact point carried by the object's (or the hand's) motion, frame pixels, over `span`.
fn trajectory(
    seq: &SequenceDir,
    opts: &Hoi4dOptions,
    contact_mask: &GrayImage,
    contact: &Contact,
    span: &TrajectorySpan,
    read_mask: &dyn Fn(usize) -> Result<Option<GrayImage>, EpisodeError>,
) -> Result<Vec<[f32; 2]>, EpisodeError> {
    // Pixel centres map onto pixel centres when mask and frame sizes differ.
    let [sx, sy] = span.scale;
    let to_frame = |p: [f64; 2]| [(p[0] + 0.5) * sx - 0.5, (p[1] + 0.5) * sy - 0.5];
    let start = to_frame(contact.point);
    let moved = |c0: [f64; 2], c: [f64; 2]| [(start[0] + c[0] - c0[0]) as f32, (start[1] + c[1] - c0[1]) as f32];
    if opts.use_hand_pose {
        let root = opts.hand_pose_dir.clone().unwrap_or_else(|| seq.dataset_root().join(HAND_POSE_DIR));
        if root.is_dir() {
            let centres: Vec<Option<[f64; 2]>> =
                (span.from..=span.to).map(|f| hand_centre(&root, &seq.id, f)).collect::<Result<_, _>>()?;
            // Keypoints are frame pixels already; used only when no frame lacks them.
            if let Some(centres) = centres.into_iter().collect::<Option<Vec<_>>>() {
                return Ok(centres.iter().map(|&c| moved(centres[0], c)).collect());
            }
        }
    }
    let label = contact.object_label;
    let (c0, _) = centroid(contact_mask, label).expect("the contact label has pixels");
    let c0 = to_frame(c0);
    let mut out = vec![moved(c0, c0)];
    for f in span.from + 1..=span.to {
        if let Some(m) = read_mask(f)?
            && let Some((c, _)) = centroid(&m, label)
        {
            out.push(moved(c0, to_frame(c)));
        }
    }
    Ok(out)
}

fn read_intrinsics(seq: &SequenceDir, opts: &Hoi4dOptions, w: u32, h: u32) -> Result<Option<Intrinsics>, EpisodeError> {
    let rel = format!("{CAMERA_PARAMS_DIR}/{}/intrin.npy", seq.id.camera);
    let path = match &opts.camera_params_dir {
        Some(d) => Some(d.join(&seq.id.camera).join("intrin.npy")).filter(|p| p.is_file()),
        None => find_upwards(&seq.dataset_root(), &rel, 3),
    };
    let Some(path) = path else {
        tracing::debug!(camera = %seq.id.camera, "no intrin.npy");
        return Ok(None);
    };
    // The npy error names the file already: the episode is the sequence reading it.
    let k = npy::read_matrix3(&path)
        .map_err(|e| EpisodeError::new(seq.dir.display().to_string(), "intrin.npy", e.to_string()))?;
    let intr = Intrinsics { fx: k[0][0], fy: k[1][1], cx: k[0][2], cy: k[1][2], width: w, height: h };
    if !intr.is_finite() || intr.fx <= 0.0 || intr.fy <= 0.0 {
        return Err(EpisodeError::new(path.display().to_string(), "intrin.npy", format!("not a camera matrix: {k:?}")));
    }
    Ok(Some(intr))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(name: &str, a: f64, b: f64) -> ActionEvent {
        ActionEvent { event: name.into(), start_s: a, end_s: b }
    }

    #[test]
    fn manipulation_run_picks_the_earliest_and_extends() {
        let verbs = Hoi4dOptions::default().manipulation_verbs;
        // Out of file order on purpose: the run is by start time.
        let events =
            [ev("Carry", 4.0, 6.0), ev("Reach out", 0.0, 2.0), ev("Pick up", 2.0, 4.0), ev("Putdown", 6.0, 7.0)];
        let (e, end) = manipulation_run(&events, &verbs).unwrap();
        assert_eq!((e.event.as_str(), end), ("Pick up", 6.0));
        let events = [ev("reachout", 0.0, 1.0), ev("open", 1.0, 3.0), ev("stop", 3.0, 4.0), ev("close", 4.0, 5.0)];
        let (e, end) = manipulation_run(&events, &verbs).unwrap();
        assert_eq!((e.event.as_str(), end), ("open", 3.0));
        assert!(manipulation_run(&[ev("Reachout", 0.0, 1.0), ev("Stop", 1.0, 2.0)], &verbs).is_none());
        assert!(manipulation_run(&[], &verbs).is_none());
    }
}
