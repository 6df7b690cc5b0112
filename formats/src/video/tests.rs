use super::*;
use crate::candidate::DepthMm;
use image::{Rgb, RgbImage};

/// Smooth, distinct frames: a gradient plus a bright square that moves 2 px per frame.
fn rgb_frames(w: u32, h: u32, n: usize) -> Vec<RgbImage> {
    (0..n)
        .map(|i| {
            RgbImage::from_fn(w, h, |x, y| {
                let sq = (x as usize).abs_diff(10 + 2 * i) < 5 && (y as usize).abs_diff(h as usize / 2) < 5;
                if sq { Rgb([250, 250, 40]) } else { Rgb([(x * 255 / w) as u8, (y * 255 / h) as u8, 90]) }
            })
        })
        .collect()
}

fn mean_abs_diff(a: &RgbImage, b: &RgbImage) -> f64 {
    let sum: u64 = a.as_raw().iter().zip(b.as_raw()).map(|(x, y)| u64::from(x.abs_diff(*y))).sum();
    sum as f64 / a.as_raw().len() as f64
}

#[test]
fn rgb_mp4_round_trips_closely() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("image.mp4");
    let frames = rgb_frames(64, 48, 12);
    write_rgb_mp4(&path, &frames, 15.0).unwrap();
    let info = probe(&path).unwrap();
    assert_eq!((info.width, info.height), (64, 48));
    assert_eq!(info.codec, "h264");
    assert!((info.fps.unwrap() - 15.0).abs() < 1e-6, "{info:?}");
    let back = read_rgb_frames(&path).unwrap();
    assert_eq!(back.len(), 12);
    for (a, b) in frames.iter().zip(&back) {
        assert_eq!(b.dimensions(), (64, 48));
        let d = mean_abs_diff(a, b);
        assert!(d < 6.0, "mean abs diff {d}");
    }
    // One frame and a range give the same pixels as the full decode.
    assert_eq!(read_rgb_frame(&path, 7).unwrap(), back[7]);
    let range = read_rgb_frame_range(&path, 3..6).unwrap();
    assert_eq!(range, back[3..6].to_vec());
    assert_eq!(count_frames(&path).unwrap(), 12);
    // No temp file left beside it.
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, vec![std::ffi::OsString::from("image.mp4")]);
}

#[test]
fn odd_size_keeps_its_size() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("odd.mp4");
    let frames = rgb_frames(33, 21, 3);
    write_rgb_mp4(&path, &frames, 10.0).unwrap();
    let back = read_rgb_frames(&path).unwrap();
    assert_eq!(back.len(), 3);
    assert_eq!(back[0].dimensions(), (33, 21));
    assert!(mean_abs_diff(&frames[1], &back[1]) < 6.0);
}

#[test]
fn depth_avi_round_trips_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("depth_video.avi");
    let frames: Vec<DepthMm> = (0..5u32)
        .map(|i| DepthMm::from_fn(64, 48, |x, y| image::Luma([((x * 997 + y * 131 + i * 7919) % 65536) as u16])))
        .collect();
    write_gray16_avi(&path, &frames, 15.0).unwrap();
    assert_eq!(probe(&path).unwrap().codec, "ffv1");
    let back = read_gray16_frames(&path).unwrap();
    assert_eq!(back, frames);
    assert_eq!(read_gray16_frame(&path, 4).unwrap(), frames[4]);
}

#[test]
fn out_of_range_frame_names_count() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.mp4");
    write_rgb_mp4(&path, &rgb_frames(16, 16, 4), 15.0).unwrap();
    match read_rgb_frame(&path, 9) {
        Err(VideoError::FrameOutOfRange { index: 9, count: 4, .. }) => {}
        other => panic!("expected FrameOutOfRange, got {other:?}"),
    }
}

#[test]
fn rgb_video_is_not_depth() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.mp4");
    write_rgb_mp4(&path, &rgb_frames(16, 16, 2), 15.0).unwrap();
    let err = read_gray16_frame(&path, 0).unwrap_err();
    assert!(matches!(err, VideoError::PixelFormat { .. }), "{err}");
    assert!(err.to_string().contains("v.mp4"), "{err}");
}

#[test]
fn empty_and_corrupt_files_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.mp4");
    std::fs::write(&empty, b"").unwrap();
    let err = read_rgb_frames(&empty).unwrap_err();
    assert!(matches!(err, VideoError::Open { .. }), "{err}");
    assert!(err.to_string().contains("empty.mp4"), "{err}");

    let junk = dir.path().join("junk.avi");
    std::fs::write(&junk, vec![0x5a; 4096]).unwrap();
    let err = read_gray16_frames(&junk).unwrap_err();
    assert!(err.to_string().contains("junk.avi"), "{err}");

    let missing = dir.path().join("missing.mp4");
    let err = read_rgb_frames(&missing).unwrap_err();
    assert!(matches!(err, VideoError::Io { .. }) && err.path() == missing, "{err}");

    // A real MP4 cut short after its header: whatever FFmpeg makes of it, never a panic, and an
    // error (if any) names the file.
    let good = dir.path().join("good.mp4");
    write_rgb_mp4(&good, &rgb_frames(32, 32, 6), 15.0).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.path().join("cut.mp4");
    std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
    if let Err(e) = read_rgb_frames(&cut) {
        assert!(e.to_string().contains("cut.mp4"), "{e}");
    }
}

#[test]
fn bad_writes_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.mp4");
    assert!(matches!(write_rgb_mp4(&path, &[], 15.0), Err(VideoError::InvalidInput { .. })));
    let mixed = vec![RgbImage::new(16, 16), RgbImage::new(8, 8)];
    assert!(matches!(write_rgb_mp4(&path, &mixed, 15.0), Err(VideoError::InvalidInput { .. })));
    assert!(matches!(write_rgb_mp4(&path, &mixed[..1], f64::NAN), Err(VideoError::InvalidInput { .. })));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

/// The `ffmpeg` command-line tool (Debian's `ffmpeg` package, which set-up installs): a test that needs it
/// fails without it rather than passing untried.
fn require_ffmpeg_cli() {
    let ok = std::process::Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success());
    assert!(ok, "no `ffmpeg` on PATH: run `make setup` (it installs Debian's ffmpeg package)");
}

#[test]
fn reads_gray16_written_by_the_ffmpeg_cli_in_other_codecs() {
    require_ffmpeg_cli();
    let dir = tempfile::tempdir().unwrap();
    let frames: Vec<DepthMm> = (0..3u32)
        .map(|i| DepthMm::from_fn(16, 8, |x, y| image::Luma([(x * 4001 + y * 37 + i * 999) as u16])))
        .collect();
    let raw: Vec<u8> = frames.iter().flat_map(|f| f.as_raw().iter().flat_map(|v| v.to_le_bytes())).collect();
    let raw_path = dir.path().join("in.raw");
    std::fs::write(&raw_path, raw).unwrap();
    // Written by ffmpeg itself: PNG-in-AVI (PNG stores gray16be: the big-endian path), FFV1 in Matroska, raw.
    for (name, codec) in [("png.avi", "png"), ("ffv1.mkv", "ffv1"), ("raw.nut", "rawvideo")] {
        let out = dir.path().join(name);
        let status = std::process::Command::new("ffmpeg")
            .args(["-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "gray16le", "-s", "16x8", "-r", "15", "-i"])
            .arg(&raw_path)
            .args(["-c:v", codec, "-pix_fmt", "gray16le"])
            .arg(&out)
            .status()
            .unwrap();
        assert!(status.success(), "ffmpeg {codec}");
        assert_eq!(read_gray16_frames(&out).unwrap(), frames, "{name}");
    }
    // And ffprobe agrees on what we write.
    let ours = dir.path().join("ours.avi");
    write_gray16_avi(&ours, &frames, 15.0).unwrap();
    let probe = std::process::Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-count_frames",
            "-show_entries",
            "stream=codec_name,pix_fmt,nb_read_frames",
            "-of",
            "csv=p=0",
        ])
        .arg(&ours)
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&probe.stdout).trim(), "ffv1,gray16le,3");
}

#[test]
fn frames_by_time_in_av1_and_h264() {
    let dir = tempfile::tempdir().unwrap();
    let frames = rgb_frames(64, 64, 30);
    for (name, opts, codec) in [
        ("a.mp4", Mp4Options::lerobot_av1(), "av1"),
        ("h.mp4", Mp4Options { gop: Some(8), ..Mp4Options::default() }, "h264"),
    ] {
        let path = dir.path().join(name);
        write_rgb_mp4_with(&path, &frames, 15.0, &opts).unwrap();
        let info = probe(&path).unwrap();
        assert_eq!(info.codec, codec);
        assert!((info.duration_s.unwrap() - 2.0).abs() < 1e-6, "{info:?}");
        let all = read_rgb_frames(&path).unwrap();
        // Seeking into the middle gives the same decoded pixels as decoding from the start.
        let got = read_rgb_frames_at(&path, &[17.0 / 15.0, 17.0 / 15.0, 25.0 / 15.0], 1e-4).unwrap();
        assert_eq!(got.len(), 3);
        assert_eq!(got[0], all[17], "{codec}");
        assert_eq!(got[1], all[17], "{codec}");
        assert_eq!(got[2], all[25], "{codec}");
        assert_eq!(read_rgb_frame_at(&path, 0.0, 1e-4).unwrap(), all[0]);
        // The frame shown at 17/15 s is source frame 17, not a neighbour.
        let d: Vec<f64> = (16..19).map(|i| mean_abs_diff(&got[0], &frames[i])).collect();
        assert!(d[1] < d[0] && d[1] < d[2] && d[1] < 8.0, "{codec}: {d:?}");
        let d: Vec<f64> = (0..2).map(|i| mean_abs_diff(&all[0], &frames[i])).collect();
        assert!(d[0] < d[1], "{codec}: first frame {d:?}");
        let past = read_rgb_frame_at(&path, 2.5, 1e-4).unwrap_err();
        assert!(matches!(past, VideoError::NoFrameAt { after: None, .. }), "{past}");
        let between = read_rgb_frame_at(&path, 0.5 / 15.0, 1e-3).unwrap_err().to_string();
        assert!(between.contains(name) && between.contains("no frame"), "{between}");
    }
    let odd = RgbImage::new(33, 20);
    let e = write_rgb_mp4_with(&dir.path().join("odd.mp4"), &[odd], 15.0, &Mp4Options::lerobot_av1()).unwrap_err();
    assert!(e.to_string().contains("even"), "{e}");
}

#[test]
fn lerobot_av1_files_have_a_sync_sample_every_gop() {
    // LeRobot's readers seek into shared files; without sync samples every seek decodes from the file's start.
    require_ffmpeg_cli();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("av1.mp4");
    write_rgb_mp4_with(&path, &rgb_frames(320, 184, 60), 15.0, &Mp4Options::lerobot_av1()).unwrap();
    let out = std::process::Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v", "-show_entries", "packet=flags", "-of", "csv"])
        .arg(&path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let keys = text.lines().filter(|l| l.contains('K')).count();
    assert_eq!((text.lines().count(), keys), (60, 30), "{text}");
    let f = read_rgb_frame_at(&path, 54.0 / 15.0, 0.02).unwrap();
    assert_eq!(f.dimensions(), (320, 184));
}
