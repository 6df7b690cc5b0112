//! The research lab over RAAP's predictor (`raap-predictor`): training with the paper's protocol on cached
//! frozen-backbone tokens ([`train`], [`run`]), the experiments and the paper's tables ([`experiment`],
//! [`tables`]), the K-sweep plot ([`plot`]), the synthetic fixture memory ([`fixture`]) and the
//! contact-transfer check under known warps ([`warp_check`]). A robot never links this crate.

pub mod bootstrap;
pub mod checkpoint;
pub mod experiment;
pub mod fixture;
pub mod plot;
pub mod run;
pub mod tables;
pub mod train;
pub mod warp_check;
