//! An [`ImageEncoder`] on ONNX Runtime: DINOv2 by default, or any ViT-style export (CLIP, SigLIP) that
//! takes an NCHW float image and gives B×N×D tokens.

use crate::config::ImageEncoderSpec;
use crate::image_encoder::{GlobalFrom, ImageEncoder, ImageFeatures};
use crate::similarity::l2_normalize;
use crate::{ModelError, Result, manifest, runtime};
use image::RgbImage;
use ort::session::Session;
use ort::value::TensorRef;
use raap_schemas::ModelInfo;
use std::sync::Mutex;

pub struct OnnxImageEncoder {
    spec: ImageEncoderSpec,
    // ORT sessions run through `&mut`; one run at a time is what 2 cores can do anyway.
    session: Mutex<Session>,
}

impl OnnxImageEncoder {
    /// Loads the model after checking its checksum (when the spec has one) and its preprocessing.
    pub fn new(spec: ImageEncoderSpec) -> Result<Self> {
        spec.preprocessing.check().map_err(|reason| ModelError::Config { path: spec.onnx.clone(), reason })?;
        manifest::verify_model_file(&spec.onnx, spec.sha256.as_deref(), &spec.id)?;
        let session = runtime::session(&spec.onnx)?;
        for name in std::iter::once(&spec.tokens_output).chain(match &spec.global {
            GlobalFrom::Output(n) => Some(n),
            _ => None,
        }) {
            if !session.outputs().iter().any(|o| o.name() == name) {
                let have: Vec<_> = session.outputs().iter().map(|o| o.name().to_string()).collect();
                return Err(ModelError::Config {
                    path: spec.onnx.clone(),
                    reason: format!("the model has no output {name:?}; it has {have:?}"),
                });
            }
        }
        Ok(Self { spec, session: Mutex::new(session) })
    }

    /// The offline default, DINOv2 ViT-S/14.
    pub fn default_dinov2() -> Result<Self> {
        Self::new(ImageEncoderSpec::default_dinov2()?)
    }

    pub fn spec(&self) -> &ImageEncoderSpec {
        &self.spec
    }

    fn run_batch(&self, images: &[&RgbImage]) -> Result<Vec<ImageFeatures>> {
        let pre = &self.spec.preprocessing;
        let (input, boxes) = pre.batch(images);
        let model = &self.spec.id;
        let bad = |reason: String| ModelError::Output { model: model.clone(), reason };
        let mut session = self.session.lock().expect("session lock poisoned");
        let tensor = TensorRef::from_array_view(&input).map_err(ModelError::ort)?;
        let outputs = session.run(ort::inputs![self.spec.input.as_str() => tensor]).map_err(ModelError::ort)?;
        let tokens = outputs[self.spec.tokens_output.as_str()].try_extract_array::<f32>().map_err(ModelError::ort)?;
        let shape = tokens.shape().to_vec();
        let [rows, cols] = [(pre.size[1] / pre.patch) as usize, (pre.size[0] / pre.patch) as usize];
        if shape.len() != 3 || shape[0] != images.len() || shape[1] != self.spec.prefix_tokens + rows * cols {
            return Err(bad(format!(
                "tokens output {shape:?}, expected [{}, {} + {rows}x{cols}, D]",
                images.len(),
                self.spec.prefix_tokens
            )));
        }
        let token_dim = shape[2];
        let global_out = match &self.spec.global {
            GlobalFrom::Output(name) => {
                let g = outputs[name.as_str()].try_extract_array::<f32>().map_err(ModelError::ort)?;
                if g.shape() != [images.len(), self.spec.dim] {
                    return Err(bad(format!(
                        "{name} is {:?}, expected [{}, {}]",
                        g.shape(),
                        images.len(),
                        self.spec.dim
                    )));
                }
                Some(g.into_owned())
            }
            _ => None,
        };
        let tokens = tokens.as_standard_layout();
        let per_image = shape[1] * token_dim;
        let flat = tokens.as_slice().expect("standard layout");
        let mut out = Vec::with_capacity(images.len());
        for (b, img) in images.iter().enumerate() {
            let all = &flat[b * per_image..(b + 1) * per_image];
            let patches = all[self.spec.prefix_tokens * token_dim..].to_vec();
            let mut global = match (&self.spec.global, &global_out) {
                (GlobalFrom::Output(_), Some(g)) => g.index_axis(ndarray::Axis(0), b).iter().copied().collect(),
                (GlobalFrom::FirstToken, _) => all[..token_dim].to_vec(),
                _ => mean_tokens(&patches, token_dim),
            };
            if global.len() != self.spec.dim {
                return Err(bad(format!(
                    "global embedding has {} values, spec says dim {}",
                    global.len(),
                    self.spec.dim
                )));
            }
            l2_normalize(&mut global);
            out.push(ImageFeatures {
                global,
                tokens: patches,
                grid: [rows, cols],
                token_dim,
                patch: pre.patch,
                input_size: pre.size,
                content_box: boxes[b],
                source_size: [img.width(), img.height()],
            });
        }
        Ok(out)
    }
}

fn mean_tokens(tokens: &[f32], dim: usize) -> Vec<f32> {
    let n = (tokens.len() / dim).max(1) as f32;
    let mut m = vec![0.0; dim];
    for t in tokens.chunks_exact(dim) {
        m.iter_mut().zip(t).for_each(|(a, b)| *a += b / n);
    }
    m
}

impl ImageEncoder for OnnxImageEncoder {
    fn info(&self) -> ModelInfo {
        self.spec.model_info()
    }

    fn dim(&self) -> usize {
        self.spec.dim
    }

    fn encode(&self, images: &[&RgbImage]) -> Result<Vec<ImageFeatures>> {
        if images.iter().any(|i| i.width() == 0 || i.height() == 0) {
            return Err(ModelError::Input("an image has zero width or height".into()));
        }
        let mut out = Vec::with_capacity(images.len());
        for chunk in images.chunks(self.spec.batch_size.max(1)) {
            out.extend(self.run_batch(chunk)?);
        }
        Ok(out)
    }
}
