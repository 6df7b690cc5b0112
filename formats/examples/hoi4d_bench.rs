//! HOI4D read/write cost at the release's size (1920×1080). Run in release:
//! `cargo run --release -p raap-formats --example hoi4d_bench -- [frames]` (default 150 frames, 15 fps).
//! Prints one table: writing a sequence, reading its candidate, and the parts of that read.

use std::time::Instant;

use image::{GrayImage, Luma, Rgb, RgbImage};
use raap_formats::hoi4d::seg::{mask_path, read_label_png};
use raap_formats::hoi4d::{ActionEvent, Hoi4dOptions, Hoi4dSequence, SequenceId, read_candidates};
use raap_formats::{DepthMm, video};

fn main() {
    let frames: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(150);
    let (w, h, fps) = (1920u32, 1080u32, 15.0);
    let contact = frames * 2 / 5;
    // A 300×200 object that the hand touches at `contact`, then both move 6 px right, 3 px up per frame.
    let boxes = |f: usize| {
        let k = f.saturating_sub(contact) as i64;
        let obj = [800 + 6 * k, 500 - 3 * k, 1100 + 6 * k, 700 - 3 * k];
        let gap = if f < contact { 200 } else { 0 };
        let hand = [900 + 6 * k, 380 - 3 * k - gap, 1000 + 6 * k, 500 - 3 * k - gap];
        (obj, hand)
    };
    let inside = |b: [i64; 4], x: u32, y: u32| {
        let (x, y) = (i64::from(x), i64::from(y));
        x >= b[0] && x < b[2] && y >= b[1] && y < b[3]
    };
    let t = Instant::now();
    let mut rgb = Vec::with_capacity(frames);
    let mut masks = Vec::with_capacity(frames);
    let mut depth = Vec::with_capacity(frames);
    for f in 0..frames {
        let (obj, hand) = boxes(f);
        masks.push(GrayImage::from_fn(w, h, |x, y| {
            Luma([if inside(obj, x, y) {
                1
            } else if inside(hand, x, y) {
                2
            } else {
                0
            }])
        }));
        rgb.push(RgbImage::from_fn(w, h, |x, y| {
            if inside(obj, x, y) { Rgb([200, 40, 40]) } else { Rgb([(x / 8) as u8, (y / 5) as u8, 90]) }
        }));
        depth.push(DepthMm::from_fn(w, h, |x, y| Luma([(600 + x / 4 + y / 3) as u16])));
    }
    let synth_s = t.elapsed().as_secs_f64();

    let root = tempfile::tempdir().expect("temp dir");
    let mut seq = Hoi4dSequence::new(
        SequenceId::new(1, 1, 5, 10, 100, 2, 1),
        &["Bottle", "Right Hand"],
        "Pick and place",
        fps,
        rgb,
    );
    seq.depth_mm = depth;
    seq.masks = masks;
    seq.camera_matrix = Some([[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]]);
    let s = |f: usize| f as f64 / fps;
    seq.events = vec![
        ActionEvent { event: "Reachout".into(), start_s: 0.0, end_s: s(contact - 3) },
        ActionEvent { event: "Pickup".into(), start_s: s(contact - 3), end_s: s(frames) },
    ];
    let t = Instant::now();
    let dir = seq.write(root.path()).expect("write");
    let write_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let c = read_candidates(root.path(), &Hoi4dOptions::default()).expect("root").next().unwrap().expect("candidate");
    let read_s = t.elapsed().as_secs_f64();
    assert_eq!(c.frame_index as usize, contact);

    let t = Instant::now();
    video::read_rgb_frame(&dir.join("align_rgb/image.mp4"), contact).unwrap();
    let rgb_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    video::read_gray16_frame(&dir.join("align_depth/depth_video.avi"), contact).unwrap();
    let depth_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    read_label_png(&mask_path(&dir.join("2Dseg/mask"), contact), 2, false).unwrap();
    let mask_s = t.elapsed().as_secs_f64();
    let size = |p: &str| std::fs::metadata(dir.join(p)).map(|m| m.len() as f64 / 1e6).unwrap_or(0.0);

    println!(
        "HOI4D sequence {w}×{h}, {frames} frames, contact at frame {contact}, {} trajectory points",
        c.trajectory_px.len()
    );
    println!("| step | seconds |");
    println!("|---|---|");
    println!("| synthesise frames (not I/O) | {synth_s:.2} |");
    println!(
        "| write sequence (mp4 {:.1} MB, depth avi {:.1} MB, {frames} mask PNGs) | {write_s:.2} |",
        size("align_rgb/image.mp4"),
        size("align_depth/depth_video.avi")
    );
    println!("| read candidate (whole) | {read_s:.2} |");
    println!("| - RGB frame {contact} (decodes frames 0..={contact}) | {rgb_s:.2} |");
    println!("| - depth frame {contact} (decodes frames 0..={contact}) | {depth_s:.2} |");
    println!("| - one mask PNG → labels | {mask_s:.3} |");
}
