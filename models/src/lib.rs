//! The model layer: image encoders (global embedding + patch tokens), text encoders and segmenters behind
//! small traits, with the offline defaults (DINOv2 ViT-S/14, all-MiniLM-L6-v2, ISNet) and user-supplied
//! ONNX exports (CLIP, SigLIP, ...) configured by a spec of path + preprocessing.
//!
//! Every model file is checked against a SHA-256 before it is loaded: the defaults against
//! `models/artifacts.toml`, user models against the `sha256` in their spec when given.

mod error;
pub mod home;
pub mod manifest;
mod runtime;

pub mod preprocess;
pub mod similarity;

mod image_encoder;
mod onnx_image;
mod segmenter;
mod text_encoder;

pub mod config;

pub use config::{ImageEncoderSpec, ModelsConfig, SegmenterSpec, TextEncoderSpec};
pub use error::ModelError;
pub use image_encoder::{GlobalFrom, ImageEncoder, ImageFeatures};
pub use onnx_image::OnnxImageEncoder;
pub use segmenter::{OnnxSegmenter, Segmenter};
pub use text_encoder::{BertTextEncoder, TextEncoder};

/// Result alias of this crate.
pub type Result<T, E = ModelError> = std::result::Result<T, E>;
