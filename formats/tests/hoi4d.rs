//! HOI4D sequences written by the crate's writer in the release layout, read back with known ground truth.
//!
//! Scene (64×48, 24 frames at 12 fps = 2 s): a 12×10 "Bottle" (label 1) sits still; a 6×6 "Right Hand"
//! (label 2) comes down onto its top edge and touches it from frame `touch`; from frame 9 (the "pickup"
//! event) both move by (+2, −1) px per frame. The contact truth is the middle of the hand's bottom edge
//! on the object's top edge at the contact frame; the direction truth is (2, −1)/√5.

use std::path::{Path, PathBuf};

use image::{GrayImage, Luma, Rgb, RgbImage};
use raap_formats::hoi4d::objpose::{Dimensions, Xyz};
use raap_formats::hoi4d::{
    self, ActionEvent, ActionSchema, Hoi4dOptions, Hoi4dSequence, ObjPose, ObjPoseStyle, SequenceId,
};
use raap_formats::{Candidate, DepthMm, EpisodeError};

const W: u32 = 64;
const H: u32 = 48;
const FRAMES: usize = 24;
const FPS: f64 = 12.0;
const MOVE_FROM: usize = 9;
const STEP: (i32, i32) = (2, -1);
const K: [[f64; 3]; 3] = [[50.0, 0.0, 32.0], [0.0, 52.0, 24.0], [0.0, 0.0, 1.0]];

/// Object box `[x0, x1) × [y0, y1)` and hand box at frame `f`.
fn boxes(f: usize, touch: usize) -> ([i32; 4], [i32; 4]) {
    let k = f.saturating_sub(MOVE_FROM) as i32;
    let (dx, dy) = (STEP.0 * k, STEP.1 * k);
    let obj = [20 + dx, 24 + dy, 32 + dx, 34 + dy];
    // Before `touch` the hand hovers 1 px higher per frame of distance (gap > contact reach for ≥ 5).
    let gap = (touch.saturating_sub(f) as i32) * 4;
    let hand = [23 + dx, 18 + dy - gap, 29 + dx, 24 + dy - gap];
    (obj, hand)
}

fn inside(b: [i32; 4], x: u32, y: u32) -> bool {
    let (x, y) = (x as i32, y as i32);
    x >= b[0] && x < b[2] && y >= b[1] && y < b[3]
}

fn masks(touch: usize) -> Vec<GrayImage> {
    (0..FRAMES)
        .map(|f| {
            let (obj, hand) = boxes(f, touch);
            GrayImage::from_fn(W, H, |x, y| {
                Luma([if inside(obj, x, y) {
                    1
                } else if inside(hand, x, y) {
                    2
                } else {
                    0
                }])
            })
        })
        .collect()
}

/// Background brightness changes per frame, so the returned frame shows which one it is.
fn background(f: usize) -> u8 {
    30 + 8 * f as u8
}

fn rgb(touch: usize) -> Vec<RgbImage> {
    (0..FRAMES)
        .map(|f| {
            let (obj, hand) = boxes(f, touch);
            RgbImage::from_fn(W, H, |x, y| {
                if inside(obj, x, y) {
                    Rgb([200, 30, 30])
                } else if inside(hand, x, y) {
                    Rgb([230, 180, 150])
                } else {
                    Rgb([background(f); 3])
                }
            })
        })
        .collect()
}

fn depth() -> Vec<DepthMm> {
    (0..FRAMES).map(|f| DepthMm::from_fn(W, H, |x, y| Luma([(700 + 10 * f as u32 + x + 3 * y) as u16]))).collect()
}

fn events() -> Vec<ActionEvent> {
    let e = |name: &str, a: f64, b: f64| ActionEvent { event: name.into(), start_s: a, end_s: b };
    // Frames: reachout 0–5, grasp 6–8, pickup 9–20, putdown 21–23.
    vec![e("Reachout", 0.0, 0.5), e("Grasp", 0.5, 0.75), e("Pickup", 0.75, 1.75), e("Putdown", 1.75, 2.0)]
}

fn sequence(id: SequenceId, touch: usize) -> Hoi4dSequence {
    let mut s = Hoi4dSequence::new(id, &["Bottle", "Right Hand", "Mug"], "Pick and place", FPS, rgb(touch));
    s.depth_mm = depth();
    s.masks = masks(touch);
    s.events = events();
    s.camera_matrix = Some(K);
    s.objpose = (0..FRAMES)
        .map(|f| {
            vec![ObjPose {
                label: "Bottle".into(),
                center: Xyz { x: 0.01 * f as f64, y: 0.0, z: 0.6 },
                rotation: Xyz { x: 0.0, y: 0.0, z: 0.1 },
                dimensions: Dimensions { length: 0.07, width: 0.07, height: 0.2 },
            }]
        })
        .collect();
    s
}

fn bottle_id(task: u32) -> SequenceId {
    SequenceId::new(1, 1, 5, 10, 100, 2, task)
}

fn read_one(dir: &Path) -> Result<Candidate, EpisodeError> {
    let mut all: Vec<_> = hoi4d::read_candidates(dir, &Hoi4dOptions::default()).unwrap().collect();
    assert_eq!(all.len(), 1);
    all.remove(0)
}

fn angle_deg(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dot = a[0] * b[0] + a[1] * b[1];
    let n = (a[0].hypot(a[1])) * (b[0].hypot(b[1]));
    (dot / n).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Checks a candidate against the scene's truth for contact frame `touch`.
fn check(c: &Candidate, touch: usize) {
    assert_eq!(c.frame_index as usize, touch);
    let (obj, hand) = boxes(touch, touch);
    // The hand's bottom edge (row 23) on the object's top (row 24): the boundary is y = 23.5.
    let truth = [f64::from(hand[0] + hand[2] - 1) / 2.0, f64::from(obj[1]) - 0.5];
    let p = c.trajectory_px[0];
    let err = (f64::from(p[0]) - truth[0]).hypot(f64::from(p[1]) - truth[1]);
    assert!(err <= 2.0, "contact {p:?} vs truth {truth:?}: {err} px");
    let last = c.trajectory_px.last().unwrap();
    let dir = [f64::from(last[0] - p[0]), f64::from(last[1] - p[1])];
    let a = angle_deg(dir, [f64::from(STEP.0), f64::from(STEP.1)]);
    assert!(a <= 2.0, "direction {dir:?} is {a}° off (2, -1)");
    // Every point lies on the line (a straight path).
    for q in &c.trajectory_px {
        let off = [f64::from(q[0] - p[0]), f64::from(q[1] - p[1])];
        let cross = (-off[0] - off[1] * 2.0).abs() / 5f64.sqrt();
        assert!(cross < 0.5, "{q:?} is {cross} px off the path");
    }
    assert!(c.trajectory_px.len() >= 10, "{} points", c.trajectory_px.len());
    // The dataset's object mask at contact, frame-sized.
    let mask = c.mask.as_ref().unwrap();
    assert_eq!(mask.dimensions(), (W, H));
    for (x, y, m) in mask.enumerate_pixels() {
        assert_eq!(m[0] == 255, inside(obj, x, y), "mask at ({x}, {y})");
    }
    // The frame really is frame `touch` (its background brightness), decoded from H.264.
    let bg = c.frame.get_pixel(2, 2)[0];
    assert!(bg.abs_diff(background(touch)) <= 4, "background {bg} vs {}", background(touch));
    assert_eq!(c.depth_mm.as_ref().unwrap(), &depth()[touch], "depth is lossless");
    let i = c.intrinsics.unwrap();
    assert_eq!((i.fx, i.fy, i.cx, i.cy, i.width, i.height), (50.0, 52.0, 32.0, 24.0, W, H));
    assert_eq!(c.task, "Pick and place");
    assert_eq!(c.object_category.as_deref(), Some("Bottle"));
    assert_eq!(c.source, raap_schemas::Source::Hoi4d);
}

#[test]
fn events_schema_contact_after_event_start() {
    let root = tempfile::tempdir().unwrap();
    let dir = sequence(bottle_id(1), 8).write(root.path()).unwrap();
    assert!(dir.join("align_rgb/image.mp4").is_file() && dir.join("2Dseg/mask/00023.png").is_file());
    assert!(
        dir.join("objpose/0.json").is_file() && root.path().join("camera_params/ZY20210800001/intrin.npy").is_file()
    );
    let c = read_one(root.path()).unwrap();
    // "Grasp" starts at frame 6; the hand first touches at frame 8.
    check(&c, 8);
    assert_eq!(c.episode_id, "ZY20210800001/H1/C5/N10/S100/s02/T1");
    assert_eq!(hoi4d::read_objpose(&dir.join("objpose"), 3).unwrap()[0].center.x, 0.03);
    // A single sequence folder as the root reads the same.
    let again = read_one(&dir).unwrap();
    assert_eq!(again.trajectory_px, c.trajectory_px);
}

#[test]
fn marks_schema_padded_objpose_and_hand_keypoints() {
    let root = tempfile::tempdir().unwrap();
    let mut s = sequence(bottle_id(1), 6);
    s.action_schema = ActionSchema::Marks;
    s.objpose_style = ObjPoseStyle::PaddedObjects;
    // kps2D: 21 points around the hand box's centre, moving with it.
    s.right_hand_kps2d = (0..FRAMES)
        .map(|f| {
            let (_, h) = boxes(f, 6);
            let c = [f64::from(h[0] + h[2]) / 2.0, f64::from(h[1] + h[3]) / 2.0];
            (0..21).map(|j| [c[0] + (j % 3) as f64 - 1.0, c[1] + (j % 7) as f64 - 3.0]).collect()
        })
        .collect();
    let dir = s.write(root.path()).unwrap();
    let json = std::fs::read_to_string(dir.join("action/color.json")).unwrap();
    assert!(json.contains("markResult") && json.contains("hdTimeStart") && json.contains("Duration"), "{json}");
    assert!(dir.join("objpose/00005.json").is_file());
    assert_eq!(hoi4d::read_objpose(&dir.join("objpose"), 5).unwrap().len(), 1);
    assert!(
        root.path().join("Hand_pose/handpose_right_hand").join(bottle_id(1).to_string()).join("0.pickle").is_file()
    );
    // Masks after the contact frame removed: the trajectory can only come from the hand keypoints.
    for f in 7..FRAMES {
        std::fs::remove_file(dir.join(format!("2Dseg/mask/{f:05}.png"))).unwrap();
    }
    let c = read_one(root.path()).unwrap();
    // Touching from frame 6 = the event's start; keypoints of frames 6..=20 (pickup ends at 1.75 s = frame 21).
    assert_eq!(c.trajectory_px.len(), 15);
    check(&c, 6);
}

/// A root with one good sequence and `extra` bad ones; returns the root and the bad sequence folders.
type Tweak = fn(&mut Hoi4dSequence);

fn write_root(extra: &[(SequenceId, Tweak)]) -> (tempfile::TempDir, Vec<PathBuf>) {
    let root = tempfile::tempdir().unwrap();
    sequence(bottle_id(1), 8).write(root.path()).unwrap();
    let dirs = extra
        .iter()
        .map(|(id, tweak)| {
            let mut s = sequence(id.clone(), 8);
            tweak(&mut s);
            s.write(root.path()).unwrap()
        })
        .collect();
    (root, dirs)
}

#[test]
fn bad_sequences_are_clear_errors_and_the_batch_goes_on() {
    let (root, dirs) = write_root(&[
        (bottle_id(2), |_| {}),                  // empty video
        (bottle_id(3), |_| {}),                  // color.json without info
        (bottle_id(4), |_| {}),                  // a mask colour outside the map
        (bottle_id(5), |s| s.masks = masks(99)), // the hand never touches
        (bottle_id(6), |s| s.events.retain(|e| e.event != "Grasp" && e.event != "Pickup")),
    ]);
    std::fs::write(dirs[0].join("align_rgb/image.mp4"), b"").unwrap();
    std::fs::write(dirs[1].join("action/color.json"), br#"{"events":[]}"#).unwrap();
    let mut bad = image::open(dirs[2].join("2Dseg/mask/00008.png")).unwrap().to_rgb8();
    bad.put_pixel(5, 5, Rgb([17, 99, 3]));
    bad.save(dirs[2].join("2Dseg/mask/00008.png")).unwrap();
    // An unknown category: a C10 folder copied from a good one (the writer refuses to make one).
    let c10 = root.path().join("ZY20210800001/H1/C10/N10/S100/s02/T1");
    copy_dir(&dirs[3], &c10);

    let results: Vec<_> = hoi4d::read_candidates(root.path(), &Hoi4dOptions::default()).unwrap().collect();
    assert_eq!(results.len(), 7);
    let errs: Vec<&EpisodeError> = results.iter().filter_map(|r| r.as_ref().err()).collect();
    let find = |part: &str| {
        errs.iter().find(|e| e.path.contains(part)).unwrap_or_else(|| panic!("no error for {part}: {errs:?}"))
    };
    assert_eq!(results.iter().filter(|r| r.is_ok()).count(), 1, "{errs:?}");
    check(results.iter().find_map(|r| r.as_ref().ok()).unwrap(), 8);

    let e = find("/T2");
    assert!(e.field == "align_rgb" && e.path.ends_with("image.mp4") && e.reason.contains("cannot open"), "{e}");
    let e = find("/T3");
    assert!(e.field == "info" && e.path.ends_with("color.json"), "{e}");
    let e = find("/T4");
    assert!(e.field == "2Dseg" && e.path.ends_with("00008.png") && e.reason.contains("[17, 99, 3]"), "{e}");
    let e = find("/T5");
    assert!(e.field == "2Dseg" && e.reason.contains("no hand–object contact"), "{e}");
    let e = find("/T6");
    assert!(e.field == "events" && e.reason.contains("Reachout"), "{e}");
    let e = find("/C10/");
    assert!(e.field == "category" && e.reason.contains("unknown category C10"), "{e}");
}

#[test]
fn whole_input_problems_fail_up_front() {
    let root = tempfile::tempdir().unwrap();
    let err = hoi4d::read_candidates(root.path(), &Hoi4dOptions::default()).err().unwrap();
    assert!(err.to_string().contains("no HOI4D sequence"), "{err}");
    let dir = sequence(bottle_id(1), 8).write(root.path()).unwrap();
    std::fs::remove_dir_all(root.path().join("definitions")).unwrap();
    let err = hoi4d::read_candidates(&dir, &Hoi4dOptions::default()).err().unwrap();
    assert!(err.to_string().contains("definitions"), "{err}");
    // Definitions given explicitly are used.
    let defs = tempfile::tempdir().unwrap();
    let mut d = hoi4d::Definitions::default();
    d.merge(5, &hoi4d::CategoryRow::new("Bottle", &["Bottle", "Right Hand"]), 1, "Pick and place").unwrap();
    d.write(defs.path()).unwrap();
    let opts = Hoi4dOptions { definitions_dir: Some(defs.path().to_path_buf()), ..Hoi4dOptions::default() };
    let c: Vec<_> = hoi4d::read_candidates(&dir, &opts).unwrap().collect();
    check(c[0].as_ref().unwrap(), 8);
}

#[test]
fn writer_refuses_inconsistent_input() {
    let root = tempfile::tempdir().unwrap();
    sequence(bottle_id(1), 8).write(root.path()).unwrap();
    let mut other_k = sequence(bottle_id(2), 8);
    other_k.camera_matrix = Some([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]]);
    assert!(other_k.write(root.path()).unwrap_err().to_string().contains("intrin.npy"));
    let mut other_labels = sequence(bottle_id(2), 8);
    other_labels.labels = vec!["Cap".into(), "Right Hand".into(), "Mug".into()];
    assert!(other_labels.write(root.path()).unwrap_err().to_string().contains("labels"));
    let mut short = sequence(bottle_id(2), 8);
    short.masks.pop();
    assert!(short.write(root.path()).unwrap_err().to_string().contains("masks has 23 frames"));
    let mut bad_label = sequence(bottle_id(2), 8);
    bad_label.masks[3].put_pixel(0, 0, Luma([7]));
    assert!(bad_label.write(root.path()).unwrap_err().to_string().contains("label 7"));
    let unknown = sequence(SequenceId::new(1, 1, 10, 1, 1, 1, 1), 8);
    assert!(unknown.write(root.path()).unwrap_err().to_string().contains("unknown category C10"));
    // None of the refused sequences left a folder behind.
    assert!(!bottle_id(2).dir_under(root.path()).exists());
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}
