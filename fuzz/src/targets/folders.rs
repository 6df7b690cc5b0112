//! Targets whose reader takes a folder: DROID raw episodes (metadata, `trajectory.h5`), HOI4D sequences
//! (`color.json`, masks, `intrin.npy`), the memory (manifest, Parquet parts) and its index (header, files).
//! Each copies its real-layout template once, puts the input in place of one file, reads the folder, and puts
//! the original back. Where the layout checksums a file (memory parts, index files), the checksum is fixed up
//! to the input's, so the parser behind the checksum is what gets fuzzed.

use std::path::{Path, PathBuf};

use raap_formats::droid::DroidOptions;
use raap_formats::hoi4d::Hoi4dOptions;
use raap_schemas::MemoryDir;
use sha2::{Digest, Sha256};

use super::{Harness, Target, copy_dir, template, text};

pub fn targets() -> Vec<Target> {
    vec![
        Target { name: "droid_raw_metadata", reads: "DROID raw metadata_<id>.json", make: droid_raw_metadata },
        Target { name: "droid_raw_trajectory", reads: "DROID raw trajectory.h5 (HDF5)", make: droid_raw_trajectory },
        Target { name: "hoi4d_color_json", reads: "HOI4D action/color.json (both schemas)", make: hoi4d_color_json },
        Target { name: "hoi4d_mask", reads: "HOI4D 2Dseg mask PNG", make: hoi4d_mask },
        Target { name: "hoi4d_intrin_npy", reads: "HOI4D camera_params intrin.npy", make: hoi4d_intrin_npy },
        Target { name: "memory_manifest", reads: "memory manifest.json", make: memory_manifest },
        Target { name: "memory_part", reads: "memory Parquet part (checksum fixed up)", make: memory_part },
        Target { name: "index_header", reads: "index header.json", make: index_header },
        Target { name: "index_ids", reads: "index ids.txt (checksum fixed up)", make: index_ids },
        Target { name: "index_vectors", reads: "index vectors.f32 (checksum fixed up)", make: index_vectors },
    ]
}

type Read = Box<dyn Fn(&Path) -> Result<(), String>>;
type Fixup = Box<dyn Fn(&Path, &Path, &[u8]) -> std::io::Result<()>>;

/// A template copy with one file under fuzz.
struct FolderHarness {
    dir: tempfile::TempDir,
    /// Relative to the copy's root.
    file: PathBuf,
    /// The files to restore after each input (the fuzzed one, and any the fix-up rewrote).
    originals: Vec<(PathBuf, Vec<u8>)>,
    read: Read,
    fixup: Option<Fixup>,
}

impl Harness for FolderHarness {
    fn run(&mut self, input: &[u8]) -> Result<(), String> {
        let root = self.dir.path();
        let path = root.join(&self.file);
        std::fs::write(&path, input).map_err(text)?;
        if let Some(f) = &self.fixup {
            f(root, &self.file, input).map_err(text)?;
        }
        let result = (self.read)(root);
        for (p, bytes) in &self.originals {
            std::fs::write(root.join(p), bytes).map_err(text)?;
        }
        result
    }
}

/// The first file under `root` (depth first, sorted) that `pick` accepts, relative to `root`.
fn find_file(root: &Path, pick: &dyn Fn(&Path) -> bool) -> Option<PathBuf> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(root).ok()?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            if let Some(f) = find_file(&p, pick) {
                return Some(p.file_name().map(PathBuf::from).unwrap_or_default().join(f));
            }
        } else if pick(&p) {
            return p.file_name().map(PathBuf::from);
        }
    }
    None
}

fn folder(
    template_name: &str,
    pick: &dyn Fn(&Path) -> bool,
    also_restore: &[&str],
    read: Read,
    fixup: Option<Fixup>,
) -> anyhow::Result<Box<dyn Harness>> {
    let from = template(template_name);
    let dir = tempfile::tempdir()?;
    copy_dir(&from, dir.path()).map_err(|e| anyhow::anyhow!("{}: cannot copy the template: {e}", from.display()))?;
    let file = find_file(dir.path(), pick)
        .ok_or_else(|| anyhow::anyhow!("{}: the template has no file to fuzz here", from.display()))?;
    let mut originals = vec![(file.clone(), std::fs::read(dir.path().join(&file))?)];
    for extra in also_restore {
        originals.push((PathBuf::from(extra), std::fs::read(dir.path().join(extra))?));
    }
    Ok(Box::new(FolderHarness { dir, file, originals, read, fixup }))
}

fn name_is(pred: impl Fn(&str) -> bool + 'static) -> impl Fn(&Path) -> bool {
    move |p: &Path| p.file_name().and_then(|n| n.to_str()).is_some_and(&pred)
}

fn read_droid_raw(root: &Path) -> Result<(), String> {
    let dirs = raap_formats::droid::raw::find_episode_dirs(root).map_err(text)?;
    let dir = dirs.first().ok_or("no episode folder")?;
    raap_formats::droid::raw::read_episode_candidate(dir, "fuzz/episode", &DroidOptions::default())
        .map(|_| ())
        .map_err(text)
}

fn droid_raw_metadata() -> anyhow::Result<Box<dyn Harness>> {
    let pick = name_is(|n| n.starts_with("metadata_") && n.ends_with(".json"));
    folder("droid_raw", &pick, &[], Box::new(read_droid_raw), None)
}

fn droid_raw_trajectory() -> anyhow::Result<Box<dyn Harness>> {
    folder("droid_raw", &name_is(|n| n == "trajectory.h5"), &[], Box::new(read_droid_raw), None)
}

fn read_hoi4d(root: &Path) -> Result<(), String> {
    let mut n = 0;
    for c in raap_formats::hoi4d::read_candidates(root, &Hoi4dOptions::default()).map_err(text)? {
        c.map_err(text)?;
        n += 1;
    }
    if n == 0 { Err("no sequence read".into()) } else { Ok(()) }
}

fn hoi4d_color_json() -> anyhow::Result<Box<dyn Harness>> {
    folder("hoi4d", &name_is(|n| n == "color.json"), &[], Box::new(read_hoi4d), None)
}

fn hoi4d_mask() -> anyhow::Result<Box<dyn Harness>> {
    // Frame 6 lies on the post-contact path, so the reader decodes it (the seed is that file).
    let pick =
        |p: &Path| p.file_name().is_some_and(|n| n == "00006.png") && p.components().any(|c| c.as_os_str() == "2Dseg");
    folder("hoi4d", &pick, &[], Box::new(read_hoi4d), None)
}

fn hoi4d_intrin_npy() -> anyhow::Result<Box<dyn Harness>> {
    folder("hoi4d", &name_is(|n| n == "intrin.npy"), &[], Box::new(read_hoi4d), None)
}

/// Opens the memory and reads every entry and the task table, as every consumer does first.
fn read_memory(root: &Path) -> Result<(), String> {
    let m = MemoryDir::open(root).map_err(text)?;
    m.entries().map_err(text)?;
    m.tasks().map_err(text)?;
    Ok(())
}

fn memory_manifest() -> anyhow::Result<Box<dyn Harness>> {
    folder(
        "memory",
        &|p: &Path| p.file_name().is_some_and(|n| n == "manifest.json") && !in_index(p),
        &[],
        Box::new(read_memory),
        None,
    )
}

fn in_index(p: &Path) -> bool {
    p.components().any(|c| c.as_os_str() == "index")
}

/// The manifest's record of the fuzzed part gets the input's size and SHA-256.
fn fix_manifest(root: &Path, file: &Path, input: &[u8]) -> std::io::Result<()> {
    let path = root.join("manifest.json");
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&path)?)?;
    let rel = file.to_string_lossy();
    for f in m["files"].as_array_mut().into_iter().flatten() {
        if f["path"].as_str() == Some(&rel) {
            f["bytes"] = input.len().into();
            f["sha256"] = hex::encode(Sha256::digest(input)).into();
        }
    }
    std::fs::write(path, serde_json::to_vec_pretty(&m)?)
}

fn memory_part() -> anyhow::Result<Box<dyn Harness>> {
    let pick = |p: &Path| p.extension().is_some_and(|e| e == "parquet") && !in_index(p);
    folder("memory", &pick, &["manifest.json"], Box::new(read_memory), Some(Box::new(fix_manifest)))
}

/// Opens the index as the query engine does and runs one search over every row.
fn read_index(root: &Path) -> Result<(), String> {
    let index = raap_index::Index::open(root).map_err(text)?;
    let q = vec![0.1f32; index.dim()];
    index.search_rows(&q, &[], 3, Default::default());
    Ok(())
}

fn index_header() -> anyhow::Result<Box<dyn Harness>> {
    let pick = |p: &Path| p.file_name().is_some_and(|n| n == "header.json") && in_index(p);
    folder("memory", &pick, &[], Box::new(read_index), None)
}

/// The header's record of the fuzzed file gets the input's size and CRC-32C.
fn fix_header(root: &Path, file: &Path, input: &[u8]) -> std::io::Result<()> {
    let path = root.join("index").join("header.json");
    let mut h: serde_json::Value = serde_json::from_slice(&std::fs::read(&path)?)?;
    let name = file.file_name().unwrap_or_default().to_string_lossy().into_owned();
    h["files"][&name] = serde_json::json!({"bytes": input.len(), "crc32c": crc32c::crc32c(input)});
    std::fs::write(path, serde_json::to_vec_pretty(&h)?)
}

fn index_file(name: &'static str) -> anyhow::Result<Box<dyn Harness>> {
    let pick = move |p: &Path| p.file_name().is_some_and(|n| n == name) && in_index(p);
    folder("memory", &pick, &["index/header.json"], Box::new(read_index), Some(Box::new(fix_header)))
}

fn index_ids() -> anyhow::Result<Box<dyn Harness>> {
    index_file("ids.txt")
}

fn index_vectors() -> anyhow::Result<Box<dyn Harness>> {
    index_file("vectors.f32")
}
