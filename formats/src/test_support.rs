//! For tests here and in other crates that check our writers and readers against real Python + numpy.

use std::process::Command;

/// A Python with numpy: `RAAP_NUMPY_PYTHON` (set by the Makefile to set-up's venv), else `python3` if it
/// imports numpy. Panics when there is none: such a test's real part is missing, and it must not pass.
pub fn numpy_python() -> String {
    let candidates = std::env::var("RAAP_NUMPY_PYTHON").into_iter().chain(["python3".to_string()]);
    candidates
        .into_iter()
        .find(|py| Command::new(py).args(["-c", "import numpy"]).output().is_ok_and(|o| o.status.success()))
        .expect("no Python with numpy: run `make setup` and set RAAP_NUMPY_PYTHON=.raap/cache/venv-onnx/bin/python")
}

/// A synthetic DROID episode with known geometry, for the formats' tests and the fuzzers' seeds.
pub mod synthetic;
