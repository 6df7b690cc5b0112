//! One ONNX Runtime environment per process, loaded dynamically from the PyPI wheel's library
//! (`ORT_DYLIB_PATH` overrides the manifest's verified copy).

use crate::{ModelError, Result, manifest};
use ort::environment::Environment;
use ort::session::Session;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

static ENV: OnceLock<std::result::Result<Environment, String>> = OnceLock::new();

fn library_path() -> Result<PathBuf> {
    match std::env::var_os("ORT_DYLIB_PATH") {
        Some(p) => Ok(PathBuf::from(p)),
        None => manifest::verified_path("onnxruntime"),
    }
}

/// The process-wide ONNX Runtime environment.
pub(crate) fn environment() -> Result<Environment> {
    ENV.get_or_init(|| {
        let lib = library_path().map_err(|e| e.to_string())?;
        let builder = ort::init_from(&lib).map_err(|e| format!("loading {}: {e}", lib.display()))?;
        builder.with_name("raap").build().map_err(|e| e.to_string())
    })
    .clone()
    .map_err(ModelError::Ort)
}

/// Opens an ONNX model as a session on the CPU.
pub(crate) fn session(model: &Path) -> Result<Session> {
    let env = environment()?;
    let mut builder = Session::builder(&env).map_err(ModelError::ort)?;
    builder.commit_from_file(model).map_err(|e| ModelError::Ort(format!("loading {}: {e}", model.display())))
}
