//! RAAP's predictor: the contact from the top-1 reference by dense correspondence ([`dense`]), and the
//! direction from the retrieval-augmented alignment model over K references ([`model`]), trained with the
//! paper's protocol on cached frozen-backbone tokens ([`cache`], [`train`]) and evaluated as the paper's
//! tables ([`experiment`], [`tables`]).

pub mod cache;
pub mod dense;
mod error;
pub mod experiment;
pub mod fixture;
pub mod model;
mod nn;
pub mod plot;
pub mod predict;
pub mod rng;
pub mod run;
pub mod tables;
pub mod train;
pub mod warp_check;

pub use dense::{DenseFeatures, Transfer, TransferOptions, crop_px_to_frame, transfer_contact};
pub use error::{PredictorError, Result};
pub use model::{AlignmentModel, ModelConfig, WeightMode};
pub use predict::{CheckpointConfig, Prediction, RefInput, load_checkpoint, save_checkpoint, unit};
