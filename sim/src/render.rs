//! Headless RGB-D rendering of the exterior camera (Mesa EGL through mujoco-rs).

use crate::error::{Result, SimError};
use crate::scene::{CAMERA, HEIGHT, WIDTH};
use image::{ImageBuffer, Luma, RgbImage};
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;
use mujoco_rs::wrappers::mj_model::traits::ModelType;

/// One rendered frame: RGB and z-depth along the optical axis (m), row-major, top row first.
#[derive(Debug, Clone)]
pub struct RgbdFrame {
    pub rgb: RgbImage,
    pub depth_m: Vec<f32>,
    pub width: u32,
    pub height: u32,
}

impl RgbdFrame {
    pub fn depth_at(&self, x: u32, y: u32) -> f32 {
        self.depth_m[(y * self.width + x) as usize]
    }

    /// Depth as 16-bit millimetres (HOI4D's encoding); 0 where beyond 65.535 m or invalid.
    pub fn depth_mm_u16(&self) -> ImageBuffer<Luma<u16>, Vec<u16>> {
        let px = self
            .depth_m
            .iter()
            .map(|&d| if d.is_finite() && d > 0.0 && d < 65.535 { (d * 1000.0).round() as u16 } else { 0 })
            .collect();
        ImageBuffer::from_raw(self.width, self.height, px).expect("size matches")
    }
}

/// An offscreen renderer; reuse one across scenes (a new model re-uploads its assets, no new GL context).
pub struct Renderer {
    inner: MjRenderer,
}

impl Renderer {
    pub fn new(model: &MjModel) -> Result<Self> {
        let cam = model
            .name_to_id(MjtObjBase::mjOBJ_CAMERA, CAMERA)
            .ok_or_else(|| SimError::MissingName { kind: "camera", name: CAMERA.into() })?;
        let inner = MjRenderer::builder()
            .width(WIDTH)
            .height(HEIGHT)
            .rgb(true)
            .depth(true)
            .camera(MjvCamera::new_fixed(cam))
            .build(model)
            .map_err(|e| SimError::Render(format!("{e} ({e:?})")))?;
        Ok(Renderer { inner })
    }

    /// Renders the current state of `data`.
    pub fn render<M: ModelType>(&mut self, data: &mut MjData<M>) -> Result<RgbdFrame> {
        let cam = data
            .model()
            .name_to_id(MjtObjBase::mjOBJ_CAMERA, CAMERA)
            .ok_or_else(|| SimError::MissingName { kind: "camera", name: CAMERA.into() })?;
        self.inner.set_camera(MjvCamera::new_fixed(cam));
        self.inner.sync_data(data).map_err(|e| SimError::Render(e.to_string()))?;
        self.inner.render().map_err(|e| SimError::Render(e.to_string()))?;
        let rgb = self.inner.rgb_flat().ok_or_else(|| SimError::Render("no RGB buffer".into()))?.to_vec();
        let depth_m = self.inner.depth_flat().ok_or_else(|| SimError::Render("no depth buffer".into()))?.to_vec();
        let rgb = RgbImage::from_raw(WIDTH, HEIGHT, rgb).ok_or_else(|| SimError::Render("RGB size".into()))?;
        Ok(RgbdFrame { rgb, depth_m, width: WIDTH, height: HEIGHT })
    }
}
