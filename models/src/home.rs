//! Where set-up installed the native libraries and models ([`raap_cli::find_raap_home`]).

use crate::{ModelError, Result};
use std::path::PathBuf;

/// The raap home folder.
pub fn raap_home() -> Result<PathBuf> {
    raap_cli::find_raap_home().map_err(|searched| ModelError::NoHome { searched })
}
