//! A source's input units, listed without reading them, and the candidates of the chosen ones.
//!
//! A unit is what one look at the folder names: a DROID raw episode folder (its path under the source root), an
//! HOI4D sequence (its `ZY…/H…/…/T…` id), a RAM pickle (its path under the root), an RLDS shard (its file
//! name), a LeRobot episode (its index). A run skips the units the memory's manifest already records, so a
//! run with nothing new reads no episode.

use std::collections::HashSet;
use std::path::Path;

use raap_formats::droid::{DroidOptions, ExteriorCamera, load_intrinsics_json};
use raap_formats::hoi4d::Hoi4dOptions;
use raap_formats::{Candidate, EpisodeError, FormatError};

use serde::Serialize;

use super::config::{Camera, PipelineFile, SourceKind, SourceSpec};

pub type Candidates = Box<dyn Iterator<Item = Result<Candidate, EpisodeError>>>;

/// `kind:id`, the form the memory manifest records.
pub fn unit_key(kind: SourceKind, id: &str) -> String {
    format!("{}:{id}", kind.as_str())
}

fn droid_options(spec: &SourceSpec) -> Result<DroidOptions, FormatError> {
    let intrinsics = match &spec.intrinsics {
        Some(p) => Some(load_intrinsics_json(p)?),
        None => None,
    };
    Ok(DroidOptions {
        camera: match spec.camera {
            Some(Camera::Ext2) => ExteriorCamera::Two,
            Some(Camera::Ext1) | None => ExteriorCamera::One,
        },
        intrinsics,
        ..DroidOptions::default()
    })
}

fn hoi4d_options(spec: &SourceSpec) -> Hoi4dOptions {
    Hoi4dOptions {
        definitions_dir: spec.definitions.clone(),
        camera_params_dir: spec.camera_params.clone(),
        ..Default::default()
    }
}

/// The id raap-ingest gives a raw episode folder: its path under the root (the folder's name when it is the root).
fn raw_id(root: &Path, dir: &Path) -> String {
    let id = dir.strip_prefix(root).unwrap_or(dir).display().to_string();
    if id.is_empty() { dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default() } else { id }
}

/// Every unit of the source, in reading order. A missing or malformed source is one error naming its path.
pub fn list_units(spec: &SourceSpec) -> Result<Vec<String>, FormatError> {
    let root = spec.path.as_path();
    Ok(match spec.kind {
        SourceKind::DroidRaw => {
            raap_formats::droid::raw::find_episode_dirs(root)?.iter().map(|d| raw_id(root, d)).collect()
        }
        SourceKind::Hoi4d => raap_formats::hoi4d::find_sequences(root)?.iter().map(|s| s.id.to_string()).collect(),
        SourceKind::RamPkl => {
            let (base, files) = raap_formats::ram_pkl::list_pickles(root)?;
            files.iter().map(|f| f.strip_prefix(&base).unwrap_or(f).display().to_string()).collect()
        }
        SourceKind::DroidRlds => raap_formats::droid::rlds::list_shards(root)?
            .iter()
            .map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default())
            .collect(),
        SourceKind::Lerobot => {
            raap_formats::lerobot::LerobotDataset::open(root)?.episode_indices().iter().map(u64::to_string).collect()
        }
    })
}

/// The candidates of the units in `ids` (ids from [`list_units`]), read lazily in the reader's order.
pub fn candidates(spec: &SourceSpec, ids: HashSet<String>) -> Result<Candidates, FormatError> {
    let root = spec.path.clone();
    Ok(match spec.kind {
        SourceKind::DroidRaw => {
            let opts = droid_options(spec)?;
            let dirs = raap_formats::droid::raw::find_episode_dirs(&root)?;
            Box::new(dirs.into_iter().filter_map(move |dir| {
                let id = raw_id(&root, &dir);
                ids.contains(&id).then(|| raap_formats::droid::raw::read_episode_candidate(&dir, &id, &opts))
            }))
        }
        SourceKind::Hoi4d => Box::new(raap_formats::hoi4d::read_candidates_where(&root, &hoi4d_options(spec), &|s| {
            ids.contains(&s.id.to_string())
        })?),
        SourceKind::RamPkl => Box::new(raap_formats::ram_pkl::read_candidates_where(&root, &|rel| ids.contains(rel))?),
        SourceKind::DroidRlds => {
            let opts = droid_options(spec)?;
            let shards: Vec<_> = raap_formats::droid::rlds::list_shards(&root)?
                .into_iter()
                .filter(|p| p.file_name().is_some_and(|n| ids.contains(n.to_string_lossy().as_ref())))
                .collect();
            Box::new(raap_formats::droid::rlds::read_shard_candidates(shards, &opts))
        }
        SourceKind::Lerobot => {
            let opts = droid_options(spec)?;
            let ds = raap_formats::lerobot::LerobotDataset::open(&root)?;
            let chosen: Vec<u64> = ds.episode_indices().into_iter().filter(|i| ids.contains(&i.to_string())).collect();
            Box::new(ds.into_candidates(Some(chosen), &opts))
        }
    })
}

/// One source's part of the run.
#[derive(Debug, Clone, Serialize)]
pub struct SourceRun {
    pub kind: &'static str,
    pub path: String,
    pub units: usize,
    pub new_units: usize,
    pub entries: usize,
    /// Why the source could not be listed (missing folder, no episodes); the other sources go on.
    pub error: Option<String>,
}

/// What discovery found: every source's counts, and the new units of each source that has some.
pub struct NewUnits {
    pub sources: Vec<SourceRun>,
    /// (index into the pipeline's sources, its new unit ids in reading order)
    pub new: Vec<(usize, Vec<String>)>,
    /// Sources that could not be listed (each named in its `SourceRun::error`).
    pub unlisted: usize,
}

/// The units of every source that `done` (the memory manifest's `kind:id` keys) does not hold. Names only:
/// no episode is read. A source that cannot be listed is logged and counted; the others go on.
pub fn new_units(file: &PipelineFile, done: &HashSet<String>) -> NewUnits {
    let mut found = NewUnits { sources: Vec::new(), new: Vec::new(), unlisted: 0 };
    for (i, spec) in file.sources.iter().enumerate() {
        let mut s = SourceRun {
            kind: spec.kind.as_str(),
            path: spec.path.display().to_string(),
            units: 0,
            new_units: 0,
            entries: 0,
            error: None,
        };
        match list_units(spec) {
            Ok(units) => {
                s.units = units.len();
                let new: Vec<String> = units.into_iter().filter(|u| !done.contains(&unit_key(spec.kind, u))).collect();
                s.new_units = new.len();
                if !new.is_empty() {
                    found.new.push((i, new));
                }
            }
            Err(e) => {
                tracing::error!(source = %spec.path.display(), error = %e, "source skipped");
                s.error = Some(e.to_string());
                found.unlisted += 1;
            }
        }
        found.sources.push(s);
    }
    found
}
