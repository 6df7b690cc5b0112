//! The answer in 3D: the contact in metres and the unit 3D direction, lifted from the 2D answer with the
//! frame's depth by `raap-lift` (the same code the executor runs), in the camera frame and — when the
//! camera's pose is given — in the world (robot base) frame.
//!
//! Inputs: depth as a 16-bit PNG in millimetres (0 = no reading, the DROID/HOI4D/simulator convention);
//! intrinsics as JSON `{"fx", "fy", "cx", "cy", "width", "height"}` (px); `world_from_camera` as JSON, a
//! row-major 4×4 (nested or 16 numbers, OpenCV camera frame, metres). Either JSON may also be an object
//! holding the value under its name (so a simulator `gt.json` serves for both).

use std::path::{Path, PathBuf};

use image::GrayImage;
use nalgebra::{Matrix4, Vector3};
use raap_geometry::PinholeCamera;
use raap_lift::cloud::{DepthView, ObjectCloud};
use raap_lift::lift::DirectionSource;
use raap_lift::{LiftError, LiftOptions};
use raap_schemas::Intrinsics;
use serde::Serialize;

/// What the lifting needs besides the 2D answer.
#[derive(Debug, Clone)]
pub struct DepthInput {
    /// z-depth along the optical axis (m), row-major; 0 = no reading.
    pub depth_m: Vec<f32>,
    pub width: u32,
    pub height: u32,
    pub intrinsics: Intrinsics,
    /// Row-major 4×4, OpenCV camera frame → world (m).
    pub world_from_camera: Option<[[f64; 4]; 4]>,
}

/// The 3D answer. Camera frame: OpenCV (x right, y down, z forward), metres.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Answer3d {
    pub contact_camera_m: [f64; 3],
    /// Unit.
    pub direction_camera: [f64; 3],
    /// With `world_from_camera` only.
    pub contact_world_m: Option<[f64; 3]>,
    pub direction_world: Option<[f64; 3]>,
    /// Surface normal at the contact, camera frame (unit, towards the camera).
    pub normal_camera: [f64; 3],
    /// Which rule gave the direction: the normal, gravity (with a world frame) or the tangent that projects
    /// onto the 2D direction.
    pub source: DirectionSource,
    /// The pixel whose depth gave the contact.
    pub contact_depth_px: [u32; 2],
    /// The 3D direction projected back into the image at the contact (unit, image axes).
    pub direction_reprojected_px: [f64; 2],
}

/// Errors in the 3D inputs: each names the file or field and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum DepthInputError {
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    #[error("{path}: depth is {depth_w}x{depth_h}, the image is {img_w}x{img_h}")]
    Size { path: PathBuf, depth_w: u32, depth_h: u32, img_w: u32, img_h: u32 },
}

fn file_err(path: &Path, reason: impl Into<String>) -> DepthInputError {
    DepthInputError::File { path: path.to_path_buf(), reason: reason.into() }
}

/// The JSON value of `path`, or its field `key` when it is an object holding one.
fn json_value(path: &Path, key: &str) -> Result<serde_json::Value, DepthInputError> {
    let text = std::fs::read_to_string(path).map_err(|e| file_err(path, e.to_string()))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| file_err(path, format!("not JSON: {e}")))?;
    Ok(v.get(key).cloned().unwrap_or(v))
}

/// Reads intrinsics JSON (px).
pub fn read_intrinsics(path: &Path) -> Result<Intrinsics, DepthInputError> {
    let k: Intrinsics = serde_json::from_value(json_value(path, "intrinsics")?).map_err(|e| {
        file_err(
            path,
            format!("expected intrinsics {{\"fx\", \"fy\", \"cx\", \"cy\", \"width\", \"height\"}} in px: {e}"),
        )
    })?;
    if !k.is_finite() || k.fx <= 0.0 || k.fy <= 0.0 {
        return Err(file_err(path, format!("intrinsics must be finite with fx, fy > 0, got {k:?}")));
    }
    Ok(k)
}

/// Reads a row-major 4×4 `world_from_camera` (nested rows or 16 numbers); its rotation must be a rotation.
pub fn read_world_from_camera(path: &Path) -> Result<[[f64; 4]; 4], DepthInputError> {
    let v = json_value(path, "world_from_camera")?;
    let flat: Vec<f64> = match serde_json::from_value::<Vec<Vec<f64>>>(v.clone()) {
        Ok(rows) if rows.len() == 4 && rows.iter().all(|r| r.len() == 4) => rows.concat(),
        _ => serde_json::from_value::<Vec<f64>>(v).ok().filter(|f| f.len() == 16).ok_or_else(|| {
            file_err(path, "expected world_from_camera as a row-major 4×4: [[r00, r01, r02, tx], …] or 16 numbers")
        })?,
    };
    let m = Matrix4::from_row_slice(&flat);
    let r = m.fixed_view::<3, 3>(0, 0);
    let off = (r.transpose() * r - nalgebra::Matrix3::identity()).abs().max();
    if !flat.iter().all(|x| x.is_finite()) || off > 1e-3 || (r.determinant() - 1.0).abs() > 1e-3 {
        return Err(file_err(path, "world_from_camera's upper-left 3×3 is not a rotation"));
    }
    Ok(std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)])))
}

impl DepthInput {
    /// Reads the depth PNG (16-bit, mm) and the JSON files, and checks them against the image's size.
    pub fn load(
        depth: &Path,
        intrinsics: &Path,
        world_from_camera: Option<&Path>,
        image_size: (u32, u32),
    ) -> Result<Self, DepthInputError> {
        let img = image::open(depth).map_err(|e| file_err(depth, format!("cannot read depth image: {e}")))?;
        let img = match img {
            image::DynamicImage::ImageLuma16(d) => d,
            other => {
                return Err(file_err(
                    depth,
                    format!("expected a 16-bit grey PNG of millimetres, found {:?}", other.color()),
                ));
            }
        };
        if img.dimensions() != image_size {
            return Err(DepthInputError::Size {
                path: depth.to_path_buf(),
                depth_w: img.width(),
                depth_h: img.height(),
                img_w: image_size.0,
                img_h: image_size.1,
            });
        }
        let k = read_intrinsics(intrinsics)?;
        if (k.width, k.height) != image_size {
            return Err(file_err(
                intrinsics,
                format!("intrinsics are for {}x{}, the image is {}x{}", k.width, k.height, image_size.0, image_size.1),
            ));
        }
        Ok(DepthInput {
            depth_m: img.as_raw().iter().map(|&mm| f32::from(mm) / 1000.0).collect(),
            width: img.width(),
            height: img.height(),
            intrinsics: k,
            world_from_camera: world_from_camera.map(read_world_from_camera).transpose()?,
        })
    }
}

/// Lifts a 2D affordance (frame px) with the object's frame-sized mask (non-zero = object).
pub fn lift_answer(
    input: &DepthInput,
    mask: &GrayImage,
    contact_px: [f32; 2],
    direction_px: [f32; 2],
) -> Result<Answer3d, LiftError> {
    let identity = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
    let world_from_camera = input.world_from_camera.unwrap_or(identity);
    let camera = PinholeCamera::from_matrix(input.intrinsics, &world_from_camera);
    // Gravity is known only in a world frame; a bare camera frame keeps the normal and tangent rules.
    let opts = LiftOptions { up_world: input.world_from_camera.map(|_| [0.0, 0.0, 1.0]), ..LiftOptions::default() };
    let depth = DepthView { depth_m: &input.depth_m, width: input.width, height: input.height };
    let cloud = ObjectCloud::from_depth(&depth, mask, &camera, opts.normal_radius_m, 3)?;
    let a =
        raap_lift::lift(&depth, mask, &camera, &cloud, contact_px.map(f64::from), direction_px.map(f64::from), &opts)?;
    let p = Vector3::from(a.contact_world_m);
    let to_camera = |d: [f64; 3]| -> [f64; 3] { (camera.world_from_camera_rot.inverse() * Vector3::from(d)).into() };
    let reprojected = camera.project_direction(p, Vector3::from(a.direction_world)).unwrap_or_default();
    let world = input.world_from_camera.is_some();
    Ok(Answer3d {
        contact_camera_m: camera.camera_from_world(p).into(),
        direction_camera: to_camera(a.direction_world),
        contact_world_m: world.then_some(a.contact_world_m),
        direction_world: world.then_some(a.direction_world),
        normal_camera: to_camera(a.normal_world),
        source: a.source,
        contact_depth_px: a.contact_depth_px,
        direction_reprojected_px: reprojected.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    /// A wall 1 m in front of the camera: the lifted contact is the back-projection at 1 m, a 2D direction to
    /// the right lifts to camera +x (the tangent in the wall's plane), one down to gravity.
    #[test]
    fn lifts_on_a_wall_in_camera_and_world_frames() {
        let dir = tempfile::tempdir().unwrap();
        let (w, h) = (160u32, 120u32);
        let depth = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_pixel(w, h, image::Luma([1000]));
        let depth_path = dir.path().join("d.png");
        depth.save(&depth_path).unwrap();
        let k =
            write(dir.path(), "k.json", r#"{"fx": 100, "fy": 100, "cx": 80, "cy": 60, "width": 160, "height": 120}"#);
        // Camera 2 m above the world origin looking along world +x (camera z = world x, camera x = −world y,
        // camera y = −world z).
        let t = write(
            dir.path(),
            "t.json",
            r#"{"world_from_camera": [[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 2], [0, 0, 0, 1]]}"#,
        );
        let mask = GrayImage::from_pixel(w, h, image::Luma([255]));
        let input = DepthInput::load(&depth_path, &k, Some(&t), (w, h)).unwrap();
        // At the principal point, where pulling along the normal does not move in the image.
        let a = lift_answer(&input, &mask, [80.0, 60.0], [1.0, 0.0]).unwrap();
        let c = a.contact_camera_m;
        assert!((c[2] - 1.0).abs() < 1e-3 && c[0].abs() < 0.01 && c[1].abs() < 0.01, "{c:?}");
        let d = a.direction_camera;
        assert!(d[0] > 0.99, "right in the image is camera +x: {d:?}");
        let cw = a.contact_world_m.unwrap();
        assert!((cw[0] - c[2]).abs() < 1e-9 && (cw[1] + c[0]).abs() < 1e-9 && (cw[2] - (2.0 - c[1])).abs() < 1e-9);
        let dw = a.direction_world.unwrap();
        assert!(dw[1] < -0.99, "camera +x is world −y: {dw:?}");
        assert!(a.direction_reprojected_px[0] > 0.99);
        // Down in the image with a world frame is gravity's axis.
        let down = lift_answer(&input, &mask, [80.0, 60.0], [0.0, 1.0]).unwrap();
        assert_eq!(down.source, DirectionSource::Down);
        // Without the pose the same direction is the tangent in the wall (no gravity known).
        let bare = DepthInput { world_from_camera: None, ..input };
        let a = lift_answer(&bare, &mask, [80.0, 60.0], [0.0, 1.0]).unwrap();
        assert_eq!(a.source, DirectionSource::Tangent);
        assert!(a.contact_world_m.is_none() && a.direction_camera[1] > 0.99);
    }

    #[test]
    fn bad_inputs_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let rgb = image::RgbImage::new(4, 4);
        let png8 = dir.path().join("rgb.png");
        rgb.save(&png8).unwrap();
        let k = write(dir.path(), "k.json", r#"{"fx": 1, "fy": 1, "cx": 2, "cy": 2, "width": 4, "height": 4}"#);
        let e = DepthInput::load(&png8, &k, None, (4, 4)).unwrap_err().to_string();
        assert!(e.contains("rgb.png") && e.contains("16-bit"), "{e}");
        let d16 = dir.path().join("d.png");
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(4, 4).save(&d16).unwrap();
        let e = DepthInput::load(&d16, &k, None, (8, 4)).unwrap_err().to_string();
        assert!(e.contains("depth is 4x4, the image is 8x4"), "{e}");
        let bad_k = write(dir.path(), "bad_k.json", r#"{"fx": 1}"#);
        let e = DepthInput::load(&d16, &bad_k, None, (4, 4)).unwrap_err().to_string();
        assert!(e.contains("bad_k.json") && e.contains("expected intrinsics"), "{e}");
        let t = write(dir.path(), "t.json", "[[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]");
        let e = DepthInput::load(&d16, &k, Some(&t), (4, 4)).unwrap_err().to_string();
        assert!(e.contains("t.json") && e.contains("not a rotation"), "{e}");
        let t = write(dir.path(), "t3.json", "[1, 2, 3]");
        assert!(read_world_from_camera(&t).unwrap_err().to_string().contains("row-major 4×4"));
    }
}
