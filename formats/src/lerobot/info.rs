//! `meta/info.json`: fps, features, the `data_path` / `video_path` templates and chunk sizes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::keys::INFO_JSON;
use crate::FormatError;

/// One entry of `features`: `{"dtype": "float32", "shape": [6], "names": …}` (`dtype` `video` for cameras).
#[derive(Debug, Clone, Deserialize)]
pub struct Feature {
    pub dtype: String,
    #[serde(default)]
    pub shape: Vec<usize>,
}

/// The parts of `meta/info.json` the reader uses (others are ignored).
#[derive(Debug, Clone, Deserialize)]
pub struct Info {
    pub codebase_version: String,
    pub fps: f64,
    #[serde(default)]
    pub total_episodes: Option<u64>,
    pub chunks_size: u64,
    /// e.g. `data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet`.
    pub data_path: String,
    /// e.g. `videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4`.
    pub video_path: Option<String>,
    pub features: BTreeMap<String, Feature>,
}

impl Info {
    pub fn load(root: &Path) -> Result<Self, FormatError> {
        let path = root.join(INFO_JSON);
        let text = std::fs::read_to_string(&path).map_err(|e| FormatError::io(&path, e))?;
        let info: Info = serde_json::from_str(&text).map_err(|e| FormatError::layout(&path, format!("{e}")))?;
        if !info.codebase_version.starts_with("v3") {
            return Err(FormatError::layout(
                &path,
                format!("codebase_version {}: only LeRobot v3 datasets are read", info.codebase_version),
            ));
        }
        if !(info.fps.is_finite() && info.fps > 0.0) {
            return Err(FormatError::layout(&path, format!("fps: {} is not a positive number", info.fps)));
        }
        for (name, template) in [("data_path", Some(&info.data_path)), ("video_path", info.video_path.as_ref())] {
            if let Some(t) = template {
                format_template(t, &[("chunk_index", 0), ("file_index", 0)], "key")
                    .map_err(|e| FormatError::layout(&path, format!("{name}: {e}")))?;
            }
        }
        Ok(info)
    }

    /// The feature, or why not: named as `features.<key>` of `meta/info.json`.
    pub fn feature(&self, key: &str) -> Result<&Feature, String> {
        self.features.get(key).ok_or_else(|| format!("feature `{key}` missing from {INFO_JSON}"))
    }

    pub fn data_file(&self, root: &Path, chunk: u64, file: u64) -> PathBuf {
        let rel = format_template(&self.data_path, &[("chunk_index", chunk), ("file_index", file)], "")
            .expect("checked in load");
        root.join(rel)
    }

    pub fn video_file(&self, root: &Path, video_key: &str, chunk: u64, file: u64) -> Option<PathBuf> {
        let t = self.video_path.as_ref()?;
        let rel = format_template(t, &[("chunk_index", chunk), ("file_index", file)], video_key).expect("checked");
        Some(root.join(rel))
    }
}

/// Fills a Python `str.format` template as LeRobot writes them: `{name}` and `{name:0Nd}` for the integer
/// fields, `{video_key}` for the camera. Only that subset exists in LeRobot's templates, so no crate.
pub fn format_template(template: &str, ints: &[(&str, u64)], video_key: &str) -> Result<String, String> {
    let mut out = String::with_capacity(template.len() + 8);
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let close = rest[open..].find('}').ok_or_else(|| format!("unclosed `{{` in `{template}`"))? + open;
        let field = &rest[open + 1..close];
        let (name, spec) = field.split_once(':').unwrap_or((field, ""));
        if name == "video_key" && spec.is_empty() {
            out.push_str(video_key);
        } else {
            let value = ints
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, v)| *v)
                .ok_or_else(|| format!("unknown field `{{{field}}}` in `{template}`"))?;
            let width = match spec {
                "" | "d" => 0,
                s if s.starts_with('0') && s.ends_with('d') => {
                    s[1..s.len() - 1].parse().map_err(|_| format!("format `{s}` in `{template}`"))?
                }
                s => return Err(format!("format `{s}` in `{template}`: only `0Nd` is supported")),
            };
            out.push_str(&format!("{value:0width$}"));
        }
        rest = &rest[close + 1..];
    }
    if rest.contains('}') {
        return Err(format!("stray `}}` in `{template}`"));
    }
    out.push_str(rest);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn templates_as_lerobot_writes_them() {
        let ints = [("chunk_index", 3), ("file_index", 12)];
        let data = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet";
        assert_eq!(format_template(data, &ints, "").unwrap(), "data/chunk-003/file-012.parquet");
        let video = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4";
        assert_eq!(
            format_template(video, &ints, "observation.images.wrist_left").unwrap(),
            "videos/observation.images.wrist_left/chunk-003/file-012.mp4"
        );
        assert_eq!(format_template("f-{file_index}", &ints, "").unwrap(), "f-12");
        assert!(format_template("x-{episode_chunk:03d}", &ints, "").unwrap_err().contains("episode_chunk"));
        assert!(format_template("x-{chunk_index:>3}", &ints, "").unwrap_err().contains("0Nd"));
        assert!(format_template("x-{chunk_index", &ints, "").unwrap_err().contains("unclosed"));
    }
}
