//! Reader benchmark for DROID's LeRobot port: writes a fixture (pyarrow Parquet, FFmpeg video chunks), then
//! reads every episode into a candidate and reports episodes/s and the share of time in video decode.
//!
//! `cargo run --release -p raap-formats --example lerobot_bench -- --episodes 200 --codec av1`

use std::time::Instant;

use anyhow::Result;
use clap::{Parser, ValueEnum};
use raap_formats::droid::DroidOptions;
use raap_formats::droid::pose::{look_at_world_from_camera, pose6_from_isometry};
use raap_formats::droid::{DroidEpisode, DroidStep, RotationConvention};
use raap_formats::lerobot::fixture::{FixtureLayout, pyarrow_python, write_fixture};
use raap_formats::lerobot::read_candidates;
use raap_formats::video::VideoCodec;

#[derive(Clone, Copy, ValueEnum)]
enum Codec {
    Av1,
    H264,
}

#[derive(Parser)]
struct Args {
    /// Episodes in the fixture.
    #[arg(long, default_value_t = 200)]
    episodes: usize,
    /// Frames per episode (15 Hz).
    #[arg(long, default_value_t = 60)]
    steps: usize,
    #[arg(long, value_enum, default_value = "av1")]
    codec: Codec,
    /// Episodes per data file and per video file (LeRobot packs many into one).
    #[arg(long, default_value_t = 50)]
    per_file: usize,
}

/// A 320×180 episode: textured frames (so the codec has real work), gripper closing a third of the way in.
fn episode(i: usize, steps: usize) -> DroidEpisode {
    let contact = steps / 3;
    let wfc = look_at_world_from_camera([1.2, -0.3, 0.7], [0.5, 0.0, 0.15]);
    let steps: Vec<DroidStep> = (0..steps)
        .map(|s| {
            let t = s as f64 / steps as f64;
            let frame = image::RgbImage::from_fn(320, 180, |x, y| {
                let v = ((x as usize * 7 + y as usize * 3 + s * 5 + i * 11) % 255) as u8;
                image::Rgb([v, v.wrapping_mul(3), 255 - v])
            });
            DroidStep {
                exterior_image_1: frame,
                exterior_image_2: None,
                wrist_image: None,
                cartesian_position: [
                    0.5 + 0.1 * t,
                    0.02 * (i % 5) as f64,
                    0.1 + 0.15 * t,
                    std::f64::consts::PI,
                    0.0,
                    0.0,
                ],
                gripper_position: if s < contact { 0.0 } else { 0.8 },
                joint_position: [t; 7],
            }
        })
        .collect();
    let mut ep = DroidEpisode::new(steps, format!("task {}", i % 7));
    ep.extrinsics_exterior_1 = pose6_from_isometry(&wfc, RotationConvention::EulerXyz);
    ep
}

fn main() -> Result<()> {
    let a = Args::parse();
    let dir = tempfile::tempdir()?;
    let (codec, name) = match a.codec {
        Codec::Av1 => (VideoCodec::Av1, "AV1 (libsvtav1)"),
        Codec::H264 => (VideoCodec::H264, "H.264 (libx264)"),
    };
    let eps: Vec<_> = (0..a.episodes).map(|i| episode(i, a.steps)).collect();
    let layout = FixtureLayout {
        codec,
        episodes_per_data_file: a.per_file,
        episodes_per_video_file: a.per_file,
        episodes_per_meta_file: a.per_file,
        ..Default::default()
    };
    let t = Instant::now();
    write_fixture(dir.path(), &eps, &layout, &pyarrow_python().map_err(anyhow::Error::msg)?)?;
    let write_s = t.elapsed().as_secs_f64();
    drop(eps);

    let t = Instant::now();
    let open = Instant::now();
    let mut it = read_candidates(dir.path(), &DroidOptions::default())?;
    let open_s = open.elapsed().as_secs_f64();
    let (mut ok, mut bad) = (0, 0);
    for c in it.by_ref() {
        if c.is_ok() { ok += 1 } else { bad += 1 }
    }
    let total = t.elapsed().as_secs_f64();
    let tm = it.timings();
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!(
        "lerobot reader bench: {} episodes x {} frames, {name}, {} episodes per file",
        a.episodes, a.steps, a.per_file
    );
    println!("machine: {cores} cores; fixture written in {write_s:.1} s");
    println!("candidates {ok}, rejected {bad}");
    println!("open (info, tasks, episode tables): {:.3} s", open_s);
    println!("read: {total:.2} s = {:.1} episodes/s", a.episodes as f64 / total);
    println!(
        "  video probe + seek + decode {:.2} s ({:.1}%), data Parquet {:.2} s ({:.1}%), rest {:.2} s",
        tm.video.as_secs_f64(),
        100.0 * tm.video.as_secs_f64() / total,
        tm.parquet.as_secs_f64(),
        100.0 * tm.parquet.as_secs_f64() / total,
        total - open_s - tm.video.as_secs_f64() - tm.parquet.as_secs_f64()
    );
    Ok(())
}
