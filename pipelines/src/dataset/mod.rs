//! The affordance memory as a Lance dataset: opening, checks against a memory, publishing, indices, versions.

mod check;
mod fragments;
mod indices;
mod open;
mod publish;
mod tasks;
mod versions;

pub use check::check_compatible;
pub use fragments::{create_if_absent, write_fragments};
pub use indices::{IndexKind, IndexPolicy, IndexReport};
pub use open::{existing_entry_ids, open, open_if_exists};
pub use publish::{PublishOptions, PublishReport, commit_fragments, publish};
pub use versions::{CleanupReport, VersionInfo, cleanup, versions};

/// Lance file format the datasets are written in (stable; pylance 14 reads and writes it).
pub const FILE_FORMAT: lance_file::version::LanceFileVersion = lance_file::version::LanceFileVersion::V2_2;
