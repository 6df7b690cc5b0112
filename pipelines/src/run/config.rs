//! The pipeline file (TOML): where the memory and its dataset live, which models, and the sources to ingest.
//!
//! ```toml
//! memory = "/data/raap/memory"              # folder (relative paths: to this file's folder)
//! dataset = "s3://bucket/raap.lance"        # or a local folder
//! endpoint = "http://127.0.0.1:9000"        # optional, S3-compatible servers
//! models = "models.toml"                    # optional models config (docs/MODELS.md)
//! segmenter = "isnet"                       # optional: isnet | saliency
//!
//! [[sources]]
//! kind = "droid-raw"                        # droid-rlds | droid-raw | hoi4d | ram-pkl | lerobot
//! path = "/data/droid_raw/1.0.1"
//! intrinsics = "zed2.json"                  # optional (DROID kinds): {fx, fy, cx, cy, width, height}
//! camera = "ext1"                           # optional (DROID kinds): ext1 | ext2
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;

use raap_ingest::SegmenterChoice;

use crate::error::{PipelineError, Result};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SourceKind {
    DroidRlds,
    DroidRaw,
    Hoi4d,
    RamPkl,
    Lerobot,
}

impl SourceKind {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::DroidRlds => "droid-rlds",
            Self::DroidRaw => "droid-raw",
            Self::Hoi4d => "hoi4d",
            Self::RamPkl => "ram-pkl",
            Self::Lerobot => "lerobot",
        }
    }

    fn is_droid(self) -> bool {
        matches!(self, Self::DroidRlds | Self::DroidRaw | Self::Lerobot)
    }
}

/// DROID's exterior camera whose image and extrinsics a source uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Camera {
    Ext1,
    Ext2,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    pub kind: SourceKind,
    pub path: PathBuf,
    /// DROID kinds: intrinsics JSON of the exterior camera.
    pub intrinsics: Option<PathBuf>,
    /// DROID kinds: `ext1` (default) or `ext2`.
    pub camera: Option<Camera>,
    /// HOI4D: `definitions/` and `camera_params/` folders (default: found beside the data).
    pub definitions: Option<PathBuf>,
    pub camera_params: Option<PathBuf>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineFile {
    pub memory: PathBuf,
    pub dataset: String,
    pub endpoint: Option<String>,
    pub models: Option<PathBuf>,
    pub segmenter: Option<SegmenterChoice>,
    #[serde(default)]
    pub sources: Vec<SourceSpec>,
    /// Where the file was read from (relative paths resolve against its folder).
    #[serde(skip)]
    pub path: PathBuf,
}

/// `line N (`that line`)`: where a TOML error is, with the key it is on.
fn line_of(text: &str, byte: usize) -> String {
    let start = text[..byte.min(text.len())].rfind('\n').map_or(0, |i| i + 1);
    let line = text[start..].lines().next().unwrap_or("").trim();
    format!("line {} (`{line}`)", text[..start].matches('\n').count() + 1)
}

impl PipelineFile {
    /// Reads and checks `path`: TOML errors name the key and line; semantic errors name the key.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| PipelineError::Config {
            path: path.to_path_buf(),
            key: "(file)".into(),
            reason: e.to_string(),
        })?;
        let mut file: PipelineFile = toml::from_str(&text).map_err(|e| PipelineError::Config {
            path: path.to_path_buf(),
            key: e.span().map(|s| line_of(&text, s.start)).unwrap_or_else(|| "(file)".into()),
            reason: e.message().to_string(),
        })?;
        file.path = path.to_path_buf();
        file.resolve_and_check()?;
        Ok(file)
    }

    fn bad(&self, key: String, reason: impl Into<String>) -> PipelineError {
        PipelineError::Config { path: self.path.clone(), key, reason: reason.into() }
    }

    fn resolve_and_check(&mut self) -> Result<()> {
        let base = self.path.parent().map(Path::to_path_buf).unwrap_or_default();
        let abs = |p: &Path| if p.is_absolute() { p.to_path_buf() } else { base.join(p) };
        self.memory = abs(&self.memory);
        if !self.dataset.contains("://") {
            self.dataset = abs(Path::new(&self.dataset)).display().to_string();
        }
        self.models = self.models.as_deref().map(abs);
        if self.sources.is_empty() {
            return Err(self.bad("sources".into(), "no [[sources]] table: nothing to ingest"));
        }
        let mut errors = Vec::new();
        for (i, s) in self.sources.iter_mut().enumerate() {
            s.path = abs(&s.path);
            s.intrinsics = s.intrinsics.as_deref().map(abs);
            s.definitions = s.definitions.as_deref().map(abs);
            s.camera_params = s.camera_params.as_deref().map(abs);
            if !s.kind.is_droid() && (s.intrinsics.is_some() || s.camera.is_some()) {
                errors.push((
                    format!("sources[{i}].intrinsics/camera"),
                    format!("only for DROID kinds, not {}", s.kind.as_str()),
                ));
            }
            if s.kind != SourceKind::Hoi4d && (s.definitions.is_some() || s.camera_params.is_some()) {
                errors.push((format!("sources[{i}].definitions/camera_params"), "only for kind \"hoi4d\"".into()));
            }
        }
        match errors.into_iter().next() {
            Some((key, reason)) => Err(self.bad(key, reason)),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> (tempfile::TempDir, Result<PipelineFile>) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.toml");
        std::fs::write(&path, text).unwrap();
        let r = PipelineFile::load(&path);
        (dir, r)
    }

    fn err(text: &str) -> String {
        load(text).1.unwrap_err().to_string()
    }

    #[test]
    fn a_good_file_resolves_relative_paths_against_its_folder() {
        let (dir, r) = load(
            "memory = \"mem\"\ndataset = \"s3://b/raap.lance\"\n[[sources]]\nkind = \"droid-raw\"\npath = \"raw\"\ncamera = \"ext2\"\n",
        );
        let f = r.unwrap();
        assert_eq!(f.memory, dir.path().join("mem"));
        assert_eq!(f.dataset, "s3://b/raap.lance");
        assert_eq!((f.sources[0].kind, f.sources[0].path.clone()), (SourceKind::DroidRaw, dir.path().join("raw")));
    }

    #[test]
    fn bad_files_name_the_key_and_what_was_expected() {
        let head = "memory = \"m\"\ndataset = \"d\"\n";
        let e = err(&format!("{head}[[sources]]\nkind = \"droid\"\npath = \"x\"\n"));
        assert!(e.contains("p.toml") && e.contains("droid-raw"), "{e}");
        let e = err(&format!("{head}[[sources]]\nkind = \"hoi4d\"\npath = \"x\"\ncolour = 1\n"));
        assert!(e.contains("colour"), "{e}");
        let e = err(&format!("{head}segmenter = \"sam\"\n[[sources]]\nkind = \"hoi4d\"\npath = \"x\"\n"));
        assert!(e.contains("segmenter") && e.contains("isnet"), "{e}");
        let e = err(&format!("{head}[[sources]]\nkind = \"hoi4d\"\npath = \"x\"\ncamera = \"ext1\"\n"));
        assert!(e.contains("sources[0]") && e.contains("DROID"), "{e}");
        assert!(err(head).contains("[[sources]]"));
        assert!(err("dataset = \"d\"\n[[sources]]\nkind = \"hoi4d\"\npath = \"x\"\n").contains("memory"));
    }
}
