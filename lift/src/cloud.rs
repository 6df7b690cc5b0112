//! The object's point cloud from one RGB-D frame: back-projection of the masked depth pixels into the world,
//! the contact's surface point, and normals from local neighbourhoods (PCA).

use crate::error::{LiftError, Result};
use image::GrayImage;
use nalgebra::{Matrix3, Vector3};
use raap_geometry::PinholeCamera;

/// A depth image: z-depth along the optical axis (m), row-major; 0, negative or non-finite = no reading.
#[derive(Debug, Clone, Copy)]
pub struct DepthView<'a> {
    pub depth_m: &'a [f32],
    pub width: u32,
    pub height: u32,
}

impl DepthView<'_> {
    pub fn at(&self, x: u32, y: u32) -> Option<f64> {
        let d = *self.depth_m.get((y * self.width + x) as usize)?;
        (d.is_finite() && d > 0.0).then_some(f64::from(d))
    }
}

/// World points (m) of the object's pixels, with their pixel and a normal (unit, towards the camera).
#[derive(Debug, Clone, Default)]
pub struct ObjectCloud {
    pub points_m: Vec<Vector3<f64>>,
    pub pixels: Vec<[u32; 2]>,
    pub normals: Vec<Vector3<f64>>,
    /// Where the cloud was seen from: the camera centre (world, m). Only the near side of the object is in a
    /// single view; the grasp sampler places pinches behind it from here.
    pub eye_m: Vector3<f64>,
}

/// The surface point seen at the contact: the depth of the nearest masked pixel with valid depth within
/// `window_px` (Chebyshev distance), else of the nearest pixel with any valid depth.
pub fn contact_point(
    depth: &DepthView,
    mask: Option<&GrayImage>,
    camera: &PinholeCamera,
    contact_px: [f64; 2],
    window_px: i64,
) -> Result<(Vector3<f64>, [u32; 2])> {
    let (cx, cy) = (contact_px[0].floor() as i64, contact_px[1].floor() as i64);
    let in_mask = |x: u32, y: u32| mask.is_none_or(|m| m.get_pixel(x, y)[0] > 0);
    let mut best: [Option<(f64, u32, u32, f64)>; 2] = [None, None];
    for dy in -window_px..=window_px {
        for dx in -window_px..=window_px {
            let (x, y) = (cx + dx, cy + dy);
            if x < 0 || y < 0 || x >= i64::from(depth.width) || y >= i64::from(depth.height) {
                continue;
            }
            let (x, y) = (x as u32, y as u32);
            let Some(d) = depth.at(x, y) else { continue };
            let dist =
                ((f64::from(x) + 0.5 - contact_px[0]).powi(2) + (f64::from(y) + 0.5 - contact_px[1]).powi(2)).sqrt();
            let slot = usize::from(!in_mask(x, y));
            if best[slot].is_none_or(|b| dist < b.0) {
                best[slot] = Some((dist, x, y, d));
            }
        }
    }
    let (dist, x, y, d) = best[0].or(best[1]).ok_or(LiftError::NoDepth { px: contact_px, window_px })?;
    // On the contact's own pixel or a neighbour, the depth is read along the contact's own ray (sub-pixel: a
    // pixel is ~5 mm at 1 m on a 320×240 camera); farther away, at the pixel that has the depth.
    let at = if dist <= 1.0 { contact_px } else { [f64::from(x) + 0.5, f64::from(y) + 0.5] };
    Ok((camera.back_project(at[0], at[1], d), [x, y]))
}

/// Normal of the points within `radius_m` of `center` (smallest principal axis), oriented towards `eye`;
/// `None` with fewer than 5 neighbours.
pub fn pca_normal(
    points: &[Vector3<f64>],
    center: Vector3<f64>,
    radius_m: f64,
    eye: Vector3<f64>,
) -> Option<Vector3<f64>> {
    let near: Vec<&Vector3<f64>> = points.iter().filter(|p| (*p - center).norm() <= radius_m).collect();
    if near.len() < 5 {
        return None;
    }
    let mean = near.iter().copied().sum::<Vector3<f64>>() / near.len() as f64;
    let mut cov = Matrix3::zeros();
    for p in &near {
        let d = *p - mean;
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigen();
    let i = eig.eigenvalues.imin();
    let n: Vector3<f64> = eig.eigenvectors.column(i).into();
    Some(if n.dot(&(eye - center)) < 0.0 { -n } else { n })
}

/// The dominant surface orientation around `center`: of the per-point normals within `radius_m`, the mean of
/// the largest set within 20° of one of them. A plain PCA over a handle and the front behind it mixes two
/// surfaces; the front's many consistent normals win here.
pub fn dominant_normal(cloud: &ObjectCloud, center: Vector3<f64>, radius_m: f64) -> Option<Vector3<f64>> {
    let near: Vec<Vector3<f64>> = (0..cloud.len())
        .filter(|&i| (cloud.points_m[i] - center).norm() <= radius_m)
        .map(|i| cloud.normals[i])
        .collect();
    if near.len() < 5 {
        return None;
    }
    let cos = 20f64.to_radians().cos();
    let stride = (near.len() / 200).max(1);
    let best = near.iter().step_by(stride).max_by_key(|n| near.iter().filter(|m| n.dot(m) >= cos).count()).copied()?;
    let sum: Vector3<f64> = near.iter().filter(|m| best.dot(m) >= cos).sum();
    Some(sum.normalize())
}

impl ObjectCloud {
    /// Back-projects every masked pixel with valid depth within `max_range_m` of the camera; per-point normals
    /// from neighbours within `normal_radius_m` found in a `±window_px` pixel window.
    pub fn from_depth(
        depth: &DepthView,
        mask: &GrayImage,
        camera: &PinholeCamera,
        normal_radius_m: f64,
        window_px: i64,
    ) -> Result<Self> {
        if mask.dimensions() != (depth.width, depth.height) {
            return Err(LiftError::Input(format!(
                "mask is {}x{}, the depth image {}x{}",
                mask.width(),
                mask.height(),
                depth.width,
                depth.height
            )));
        }
        let (w, h) = (depth.width, depth.height);
        let mut grid: Vec<Option<usize>> = vec![None; (w * h) as usize];
        let mut cloud = ObjectCloud::default();
        for y in 0..h {
            for x in 0..w {
                if mask.get_pixel(x, y)[0] == 0 {
                    continue;
                }
                let Some(d) = depth.at(x, y) else { continue };
                grid[(y * w + x) as usize] = Some(cloud.points_m.len());
                cloud.points_m.push(camera.back_project(f64::from(x) + 0.5, f64::from(y) + 0.5, d));
                cloud.pixels.push([x, y]);
            }
        }
        if cloud.points_m.len() < 10 {
            return Err(LiftError::Input(format!(
                "the object mask has {} pixels with valid depth; need at least 10",
                cloud.points_m.len()
            )));
        }
        let eye = camera.center_m;
        cloud.eye_m = eye;
        cloud.normals = cloud
            .pixels
            .iter()
            .zip(&cloud.points_m)
            .map(|(&[x, y], &p)| {
                let mut near = Vec::new();
                for dy in -window_px..=window_px {
                    for dx in -window_px..=window_px {
                        let (nx, ny) = (i64::from(x) + dx, i64::from(y) + dy);
                        if nx < 0 || ny < 0 || nx >= i64::from(w) || ny >= i64::from(h) {
                            continue;
                        }
                        if let Some(j) = grid[(ny as u32 * w + nx as u32) as usize] {
                            near.push(cloud.points_m[j]);
                        }
                    }
                }
                pca_normal(&near, p, normal_radius_m, eye).unwrap_or_else(|| (eye - p).normalize())
            })
            .collect();
        Ok(cloud)
    }

    pub fn len(&self) -> usize {
        self.points_m.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points_m.is_empty()
    }
}
