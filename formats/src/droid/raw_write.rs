//! DROID raw release writer: `<root>/<LAB>/{success,failure}/<date>/<time>/` with `trajectory.h5`,
//! `recordings/MP4/<serial>.mp4` per camera that has frames, and `metadata_<uuid>.json` written last
//! (so a folder without metadata is an unfinished write). `trajectory.h5` is written under a temporary
//! name and renamed.

use std::path::{Path, PathBuf};

use image::RgbImage;
use nalgebra::Vector3;
use serde_json::json;

use super::episode::DroidEpisode;
use super::keys::{h5, metadata as mk};
use super::pose::{isometry_from_pose6, pose6_from_isometry};
use super::raw::intrinsics_file_name;
use super::rlds_write::write_json;
use super::{DROID_FPS, RotationConvention};
use crate::FormatError;

/// ZED 2 stereo baseline (m): the right eye sits this far along the left eye's +x.
pub const ZED2_BASELINE_M: f64 = 0.12;

fn h5_err(path: &Path, e: hdf5_metno::Error) -> FormatError {
    FormatError::Hdf5 { path: path.to_path_buf(), reason: e.to_string() }
}

fn group(file: &hdf5_metno::File, path: &str) -> hdf5_metno::Result<hdf5_metno::Group> {
    let mut g: hdf5_metno::Group = (**file).clone();
    for part in path.split('/') {
        g = if g.link_exists(part) { g.group(part)? } else { g.create_group(part)? };
    }
    Ok(g)
}

fn write_rows<const N: usize>(
    file: &hdf5_metno::File,
    path: &str,
    rows: &[[f64; N]],
    flat_1d: bool,
) -> hdf5_metno::Result<()> {
    let (parent, name) = path.rsplit_once('/').expect("dataset paths have a group");
    let g = group(file, parent)?;
    let data: Vec<f64> = rows.iter().flatten().copied().collect();
    let ds = if flat_1d {
        g.new_dataset::<f64>().shape([rows.len()]).create(name)?
    } else {
        g.new_dataset::<f64>().shape([rows.len(), N]).create(name)?
    };
    ds.write_raw(&data)
}

fn write_i64(file: &hdf5_metno::File, path: &str, values: &[i64]) -> hdf5_metno::Result<()> {
    let (parent, name) = path.rsplit_once('/').expect("dataset paths have a group");
    group(file, parent)?.new_dataset::<i64>().shape([values.len()]).create(name)?.write_raw(values)
}

fn next_and_velocity<const N: usize>(rows: &[[f64; N]]) -> (Vec<[f64; N]>, Vec<[f64; N]>) {
    let next: Vec<[f64; N]> = (0..rows.len()).map(|i| rows[(i + 1).min(rows.len() - 1)]).collect();
    let vel = rows.iter().zip(&next).map(|(r, n)| std::array::from_fn(|j| (n[j] - r[j]) * DROID_FPS)).collect();
    (next, vel)
}

/// The right eye's pose: the left pose moved by the baseline along its own x axis.
fn right_eye(left: &[f64; 6]) -> [f64; 6] {
    let mut iso = isometry_from_pose6(left, RotationConvention::EulerXyz);
    iso.translation.vector += iso.rotation * Vector3::new(ZED2_BASELINE_M, 0.0, 0.0);
    pose6_from_isometry(&iso, RotationConvention::EulerXyz)
}

fn write_trajectory(path: &Path, ep: &DroidEpisode) -> Result<(), FormatError> {
    let file = hdf5_metno::File::create(path).map_err(|e| h5_err(path, e))?;
    let t = ep.steps.len();
    let cart: Vec<[f64; 6]> = ep.steps.iter().map(|s| s.cartesian_position).collect();
    let grip: Vec<[f64; 1]> = ep.steps.iter().map(|s| [s.gripper_position]).collect();
    let joints: Vec<[f64; 7]> = ep.steps.iter().map(|s| s.joint_position).collect();
    let (cart_next, cart_vel) = next_and_velocity(&cart);
    let (grip_next, grip_vel) = next_and_velocity(&grip);
    let (_, joint_vel) = next_and_velocity(&joints);
    let stamps_ns: Vec<i64> = (0..t).map(|i| (i as f64 / DROID_FPS * 1e9).round() as i64).collect();
    let run = || -> hdf5_metno::Result<()> {
        write_rows(&file, h5::CARTESIAN_POSITION, &cart, false)?;
        write_rows(&file, h5::GRIPPER_POSITION, &grip, true)?;
        write_rows(&file, h5::JOINT_POSITIONS, &joints, false)?;
        write_rows(&file, h5::JOINT_VELOCITIES, &joint_vel, false)?;
        for (serial, pose) in [
            (&ep.ext1_cam_serial, ep.extrinsics_exterior_1),
            (&ep.ext2_cam_serial, ep.extrinsics_exterior_2),
            (&ep.wrist_cam_serial, ep.extrinsics_wrist),
        ] {
            write_rows(&file, &h5::camera_extrinsics_left(serial), &vec![pose; t], false)?;
            write_rows(&file, &h5::camera_extrinsics_right(serial), &vec![right_eye(&pose); t], false)?;
            let ms: Vec<i64> = stamps_ns.iter().map(|ns| ns / 1_000_000).collect();
            write_i64(&file, &h5::camera_estimated_capture(serial), &ms)?;
        }
        write_i64(
            &file,
            h5::ROBOT_TIMESTAMP_SECONDS,
            &stamps_ns.iter().map(|ns| ns / 1_000_000_000).collect::<Vec<_>>(),
        )?;
        write_i64(
            &file,
            h5::ROBOT_TIMESTAMP_NANOS,
            &stamps_ns.iter().map(|ns| ns % 1_000_000_000).collect::<Vec<_>>(),
        )?;
        write_rows(&file, h5::ACTION_CARTESIAN_POSITION, &cart_next, false)?;
        write_rows(&file, h5::ACTION_TARGET_CARTESIAN_POSITION, &cart_next, false)?;
        write_rows(&file, h5::ACTION_CARTESIAN_VELOCITY, &cart_vel, false)?;
        write_rows(&file, h5::ACTION_GRIPPER_POSITION, &grip_next, true)?;
        write_rows(&file, h5::ACTION_TARGET_GRIPPER_POSITION, &grip_next, true)?;
        write_rows(&file, h5::ACTION_GRIPPER_VELOCITY, &grip_vel, true)?;
        write_rows(&file, h5::ACTION_JOINT_VELOCITY, &joint_vel, false)?;
        Ok(())
    };
    run().map_err(|e| h5_err(path, e))?;
    file.close().map_err(|e| h5_err(path, e))
}

fn video_error(e: crate::video::VideoError) -> FormatError {
    FormatError::Video { path: e.path().to_path_buf(), reason: e.to_string() }
}

/// Writes one episode under `root` in the raw release layout; returns the episode folder.
pub fn write_raw_episode(root: &Path, ep: &DroidEpisode) -> Result<PathBuf, FormatError> {
    if ep.steps.is_empty() {
        return Err(FormatError::layout(root, "episode has no steps"));
    }
    let rel = ep.relative_folder();
    let dir = root.join(&rel);
    let mp4_dir = dir.join("recordings/MP4");
    std::fs::create_dir_all(&mp4_dir).map_err(|e| FormatError::io(&mp4_dir, e))?;

    let tmp = dir.join(".trajectory.h5.tmp");
    write_trajectory(&tmp, ep)?;
    let h5_path = dir.join(h5::TRAJECTORY_FILE);
    std::fs::rename(&tmp, &h5_path).map_err(|e| FormatError::io(&h5_path, e))?;

    let ext1: Vec<RgbImage> = ep.steps.iter().map(|s| s.exterior_image_1.clone()).collect();
    let mut mp4 = vec![(mk::EXT1_MP4_PATH, &ep.ext1_cam_serial, Some(ext1))];
    let ext2: Option<Vec<RgbImage>> = ep.steps.iter().map(|s| s.exterior_image_2.clone()).collect();
    let wrist: Option<Vec<RgbImage>> = ep.steps.iter().map(|s| s.wrist_image.clone()).collect();
    mp4.push((mk::EXT2_MP4_PATH, &ep.ext2_cam_serial, ext2));
    mp4.push((mk::WRIST_MP4_PATH, &ep.wrist_cam_serial, wrist));
    for (_, serial, frames) in &mp4 {
        if let Some(frames) = frames {
            crate::video::write_rgb_mp4(&dir.join(h5::mp4_path(serial)), frames, DROID_FPS).map_err(video_error)?;
        }
    }
    if let Some(k) = &ep.intrinsics_exterior_1 {
        let path = dir.join(intrinsics_file_name(&ep.ext1_cam_serial));
        write_json(&path, &serde_json::to_value(k).expect("intrinsics serialise"))?;
    }

    let at = ep.recorded_at;
    let uuid =
        format!("{}+{}+{}-{:02}h-{:02}m-{:02}s", ep.lab, ep.collector_id, at.date(), at.hour, at.minute, at.second);
    let release = format!("droid_raw/1.0.1/{rel}");
    let mut meta = json!({
        mk::UUID: uuid,
        mk::LAB: ep.lab,
        mk::USER: "raap",
        mk::USER_ID: ep.collector_id,
        mk::DATE: at.date(),
        mk::TIMESTAMP: format!("{}-{:02}h-{:02}m-{:02}s", at.date(), at.hour, at.minute, at.second),
        mk::HDF5_PATH: format!("{release}/{}", h5::TRAJECTORY_FILE),
        mk::BUILDING: ep.building,
        mk::SCENE_ID: 0,
        mk::SUCCESS: ep.success,
        mk::ROBOT_SERIAL: "raap-sim",
        mk::DROID_VERSION: "1.0.1",
        mk::CURRENT_TASK: ep.language_instruction,
        mk::TRAJECTORY_LENGTH: ep.steps.len(),
        mk::WRIST_CAM_SERIAL: ep.wrist_cam_serial,
        mk::EXT1_CAM_SERIAL: ep.ext1_cam_serial,
        mk::EXT2_CAM_SERIAL: ep.ext2_cam_serial,
        mk::WRIST_CAM_EXTRINSICS: ep.extrinsics_wrist,
        mk::EXT1_CAM_EXTRINSICS: ep.extrinsics_exterior_1,
        mk::EXT2_CAM_EXTRINSICS: ep.extrinsics_exterior_2,
    });
    for (key, serial, frames) in &mp4 {
        if frames.is_some() {
            meta[*key] = json!(format!("{release}/{}", h5::mp4_path(serial)));
        }
    }
    for (key, serial) in [
        (mk::WRIST_SVO_PATH, &ep.wrist_cam_serial),
        (mk::EXT1_SVO_PATH, &ep.ext1_cam_serial),
        (mk::EXT2_SVO_PATH, &ep.ext2_cam_serial),
    ] {
        meta[key] = json!(format!("{release}/recordings/SVO/{serial}.svo"));
    }
    write_json(&dir.join(format!("metadata_{uuid}.json")), &meta)?;
    Ok(dir)
}
