//! The index on disk, beside its memory:
//!
//! ```text
//! <memory>/index/header.json          written last, atomically: format, models, counts, memory hash, checksums
//! <memory>/index/gen-<n>/vectors.f32  count × dim unit f32 (little endian, row-major), memory-mapped on open
//! <memory>/index/gen-<n>/ids.txt      entry ids, one a line, row order
//! <memory>/index/gen-<n>/task_rows.u32  per-task sorted row lists, concatenated in header task order
//! <memory>/index/gen-<n>/task_text.f32  tasks × text_dim unit task-text embeddings
//! <memory>/index/gen-<n>/graph.hnsw.{graph,data}  the hnsw_rs dump of the global graph
//! <memory>/index/gen-<n>/task-<t>.hnsw.{graph,data}  the dump of task t's own graph (large tasks only)
//! ```
//! A build writes a fresh generation folder, then the header naming it, then removes older generations: a
//! crash leaves the previous index intact (or no header at all), never a half-written one.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use raap_schemas::{ManifestFile, MemoryDir};
use serde::{Deserialize, Serialize};

use crate::graph::{self, GRAPH_BASENAME, GraphParams, files_of, task_basename};
use crate::index::{Matrix, TaskInfo};
use crate::planner::PlannerConfig;
use crate::{Index, IndexError, Result};

/// 2: per-task graphs (`task_graphs`, `task-<t>.hnsw.*`) beside the global one.
pub const FORMAT_VERSION: u32 = 2;
pub const INDEX_DIR: &str = "index";
pub const HEADER_FILE: &str = "header.json";
const VECTORS: &str = "vectors.f32";
const IDS: &str = "ids.txt";
const TASK_ROWS: &str = "task_rows.u32";
const TASK_TEXT: &str = "task_text.f32";

/// Size and CRC-32C of one index file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileSum {
    pub bytes: u64,
    pub crc32c: u32,
}

/// `header.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub format_version: u32,
    /// Image embedding model of the memory.
    pub model_id: String,
    pub dim: usize,
    pub count: usize,
    pub text_model_id: Option<String>,
    pub text_dim: usize,
    /// `MemoryDir::manifest_sha256` of the memory indexed.
    pub memory_manifest_sha256: String,
    /// The memory's data files indexed, in manifest order (lets a build add only new parts).
    pub parts: Vec<ManifestFile>,
    pub tasks: Vec<TaskInfo>,
    pub graph: GraphParams,
    /// Tasks (indices into `tasks`) with their own graph, ascending.
    pub task_graphs: Vec<usize>,
    /// Folder (under `index/`) holding the files.
    pub generation: String,
    pub files: BTreeMap<String, FileSum>,
}

/// `<memory>/index`.
pub fn index_dir(memory_root: &Path) -> PathBuf {
    memory_root.join(INDEX_DIR)
}

fn stale(memory: &Path, reason: impl Into<String>) -> IndexError {
    IndexError::Stale { dir: index_dir(memory), memory: memory.to_path_buf(), reason: reason.into() }
}

/// Reads the header of the index beside `memory_root`.
pub fn read_header(memory_root: &Path) -> Result<Header> {
    let path = index_dir(memory_root).join(HEADER_FILE);
    let text = std::fs::read(&path).map_err(|e| stale(memory_root, format!("cannot read {}: {e}", path.display())))?;
    // The version first: another version's header may not parse as this one.
    #[derive(Deserialize)]
    struct Version {
        format_version: u32,
    }
    if let Ok(v) = serde_json::from_slice::<Version>(&text)
        && v.format_version != FORMAT_VERSION
    {
        return Err(stale(memory_root, format!("format version {}, expected {FORMAT_VERSION}", v.format_version)));
    }
    let h: Header = serde_json::from_slice(&text)
        .map_err(|e| stale(memory_root, format!("{} is not a valid header: {e}", path.display())))?;
    if h.format_version != FORMAT_VERSION {
        return Err(stale(memory_root, format!("format version {}, expected {FORMAT_VERSION}", h.format_version)));
    }
    Ok(h)
}

/// Checks that `h` was built from this memory's models; with `same_contents`, from exactly its contents.
pub(crate) fn check_against(h: &Header, memory: &MemoryDir, same_contents: bool) -> Result<()> {
    let (root, m) = (memory.root(), memory.manifest());
    if h.model_id != m.embedding_model.id || h.dim != m.embedding_model.dim {
        return Err(stale(
            root,
            format!(
                "built for image model {:?} ({}-d), the memory holds {:?} ({}-d)",
                h.model_id, h.dim, m.embedding_model.id, m.embedding_model.dim
            ),
        ));
    }
    if same_contents && h.memory_manifest_sha256 != memory.manifest_sha256() {
        let grown = m.files.len() > h.parts.len() && m.files[..h.parts.len()] == h.parts[..];
        let reason = if grown {
            let rows: usize = m.files[h.parts.len()..].iter().map(|f| f.rows).sum();
            format!(
                "the memory gained {} part(s) ({rows} rows) since the index was built (a build adds them without a full rebuild)",
                m.files.len() - h.parts.len()
            )
        } else {
            format!(
                "the memory changed since the index was built (manifest sha256 {}, index built from {})",
                memory.manifest_sha256(),
                h.memory_manifest_sha256
            )
        };
        return Err(stale(root, reason));
    }
    Ok(())
}

fn map_file(path: &Path) -> Result<Option<memmap2::Mmap>> {
    let f = std::fs::File::open(path).map_err(IndexError::io(path))?;
    if f.metadata().map_err(IndexError::io(path))?.len() == 0 {
        return Ok(None); // mmap of an empty file fails on Linux
    }
    // SAFETY: index files are never modified in place (a build writes a new generation), and the checksum
    // below is taken on the mapped bytes themselves.
    Ok(Some(unsafe { memmap2::Mmap::map(&f) }.map_err(IndexError::io(path))?))
}

fn sum_of(bytes: &[u8]) -> FileSum {
    FileSum { bytes: bytes.len() as u64, crc32c: crc32c::crc32c(bytes) }
}

impl Index {
    /// Opens the index beside `memory_root`, refusing one that is damaged or was built from other data or
    /// models (the error names `raap-index build --memory DIR`). The f32 matrix is memory-mapped.
    pub fn open(memory_root: impl AsRef<Path>) -> Result<Index> {
        let memory = MemoryDir::open(memory_root.as_ref())?;
        let h = read_header(memory.root())?;
        check_against(&h, &memory, true)?;
        Self::load(&memory, &h)
    }

    /// Loads the files `h` names, verifying sizes and checksums.
    pub(crate) fn load(memory: &MemoryDir, h: &Header) -> Result<Index> {
        Self::load_in(memory.root(), h)
    }

    /// Writes an index of no memory (a benchmark's synthetic rows) into `<root>/index`, like [`Index::save`].
    pub fn save_detached(&self, root: &Path) -> Result<Header> {
        self.save_in(root, "detached".into(), Vec::new())
    }

    /// Opens what [`Index::save_detached`] wrote (checksums verified; no memory to compare with).
    pub fn open_detached(root: &Path) -> Result<Index> {
        Self::load_in(root, &read_header(root)?)
    }

    fn load_in(root: &Path, h: &Header) -> Result<Index> {
        let gen_dir = index_dir(root).join(&h.generation);
        let mut maps = BTreeMap::new();
        for (name, want) in &h.files {
            let path = gen_dir.join(name);
            let map = map_file(&path).map_err(|e| stale(root, format!("{e}")))?;
            let got = sum_of(map.as_deref().unwrap_or(&[]));
            if got != *want {
                return Err(stale(
                    root,
                    format!(
                        "{} is damaged: {} bytes with CRC-32C {:08x}, header says {} bytes with {:08x}",
                        path.display(),
                        got.bytes,
                        got.crc32c,
                        want.bytes,
                        want.crc32c
                    ),
                ));
            }
            maps.insert(name.clone(), map);
        }
        let mut take = |name: &str| -> Result<Option<memmap2::Mmap>> {
            maps.remove(name).ok_or_else(|| stale(root, format!("header lists no {name}")))
        };
        let bad = |what: &str| stale(root, format!("{what} disagrees with the header"));
        let vectors = take(VECTORS)?;
        if vectors.as_ref().map_or(0, |m| m.len()) != h.count * h.dim * 4 {
            return Err(bad(VECTORS));
        }
        let ids_map = take(IDS)?;
        let ids_text = std::str::from_utf8(ids_map.as_deref().unwrap_or(&[])).map_err(|_| bad(IDS))?;
        let ids: Vec<String> =
            if h.count == 0 { Vec::new() } else { ids_text.split('\n').map(str::to_string).collect() };
        let rows_map = take(TASK_ROWS)?;
        let flat: Vec<u32> = rows_map
            .as_deref()
            .unwrap_or(&[])
            .chunks_exact(4)
            .map(|b| u32::from_le_bytes(b.try_into().unwrap()))
            .collect();
        if ids.len() != h.count || flat.len() != h.count || h.tasks.iter().map(|t| t.rows).sum::<usize>() != h.count {
            return Err(bad("ids.txt / task_rows.u32"));
        }
        let mut row_task = vec![u32::MAX; h.count];
        let mut task_rows = Vec::with_capacity(h.tasks.len());
        let mut rest = &flat[..];
        for (t, info) in h.tasks.iter().enumerate() {
            let (mine, tail) = rest.split_at(info.rows);
            for &r in mine {
                match row_task.get_mut(r as usize) {
                    Some(slot) if *slot == u32::MAX => *slot = t as u32,
                    _ => return Err(bad(TASK_ROWS)),
                }
            }
            task_rows.push(mine.to_vec());
            rest = tail;
        }
        let text_map = take(TASK_TEXT)?;
        let task_text: Vec<f32> = bytemuck::pod_collect_to_vec(text_map.as_deref().unwrap_or(&[]));
        if task_text.len() != h.tasks.len() * h.text_dim {
            return Err(bad(TASK_TEXT));
        }
        let graph =
            if h.count == 0 { graph::build(&[], h.dim, &[], h.graph) } else { graph::load(&gen_dir, GRAPH_BASENAME)? };
        if graph.get_nb_point() != h.count {
            return Err(bad("the HNSW graph's point count"));
        }
        let mut task_graphs: Vec<Option<graph::Graph>> = (0..h.tasks.len()).map(|_| None).collect();
        for &t in &h.task_graphs {
            let name = task_basename(t);
            let slot = task_graphs.get_mut(t).ok_or_else(|| bad("task_graphs"))?;
            let [g_file, d_file] = files_of(&name);
            if !h.files.contains_key(&g_file) || !h.files.contains_key(&d_file) {
                return Err(stale(root, format!("header lists no {g_file} / {d_file}")));
            }
            let g = graph::load(&gen_dir, &name)?;
            if g.get_nb_point() != h.tasks[t].rows {
                return Err(bad(&format!("the point count of {g_file}")));
            }
            *slot = Some(g);
        }
        let mut index = Index {
            model_id: h.model_id.clone(),
            dim: h.dim,
            text_model_id: h.text_model_id.clone(),
            text_dim: h.text_dim,
            tasks: h.tasks.clone(),
            task_text,
            vectors: match vectors {
                Some(m) => Matrix::Mapped(m),
                None => Matrix::Owned(Vec::new()),
            },
            ids,
            row_task,
            task_rows,
            row_pos: Vec::new(),
            graph,
            task_graphs,
            links: crate::links::Links::empty(),
            task_links: Vec::new(),
            quant: crate::quant::QuantMatrix::of(&[], h.dim),
            quant4: crate::quant4::Quant4Matrix::of(&[], h.dim),
            params: h.graph,
            planner: PlannerConfig::default(),
        };
        index.refresh_links();
        Ok(index)
    }

    /// Writes the index beside `memory` (a new generation, then the header), returning the header.
    pub fn save(&self, memory: &MemoryDir) -> Result<Header> {
        self.save_in(memory.root(), memory.manifest_sha256().to_string(), memory.manifest().files.clone())
    }

    fn save_in(&self, root: &Path, manifest_sha256: String, parts: Vec<ManifestFile>) -> Result<Header> {
        let dir = index_dir(root);
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        let generation = format!("gen-{nanos}-{}", std::process::id());
        let gen_dir = dir.join(&generation);
        std::fs::create_dir_all(&gen_dir).map_err(IndexError::io(&gen_dir))?;
        let write = |name: &str, bytes: &[u8]| -> Result<()> {
            let path = gen_dir.join(name);
            std::fs::write(&path, bytes).map_err(IndexError::io(&path))?;
            raap_schemas::crash::step(&format!("index file {}", path.display()));
            Ok(())
        };
        write(VECTORS, bytemuck::cast_slice(self.vectors.as_slice()))?;
        write(IDS, self.ids.join("\n").as_bytes())?;
        let flat: Vec<u8> = self.task_rows.iter().flatten().flat_map(|r| r.to_le_bytes()).collect();
        write(TASK_ROWS, &flat)?;
        let text: Vec<u8> = self.task_text.iter().flat_map(|v| v.to_le_bytes()).collect();
        write(TASK_TEXT, &text)?;
        let mut names: Vec<String> = [VECTORS, IDS, TASK_ROWS, TASK_TEXT].map(String::from).into();
        if !self.is_empty() {
            graph::dump(&self.graph, &gen_dir, GRAPH_BASENAME)?;
            names.extend(files_of(GRAPH_BASENAME));
        }
        let mut task_graphs = Vec::new();
        for (t, g) in self.task_graphs.iter().enumerate() {
            if let Some(g) = g {
                let name = task_basename(t);
                graph::dump(g, &gen_dir, &name)?;
                names.extend(files_of(&name));
                task_graphs.push(t);
            }
        }
        let mut files = BTreeMap::new();
        for name in names {
            let path = gen_dir.join(&name);
            let f = std::fs::File::open(&path).map_err(IndexError::io(&path))?;
            f.sync_all().map_err(IndexError::io(&path))?;
            let map = map_file(&path)?;
            files.insert(name, sum_of(map.as_deref().unwrap_or(&[])));
        }
        let h = Header {
            format_version: FORMAT_VERSION,
            model_id: self.model_id.clone(),
            dim: self.dim,
            count: self.len(),
            text_model_id: self.text_model_id.clone(),
            text_dim: self.text_dim,
            memory_manifest_sha256: manifest_sha256,
            parts,
            tasks: self.tasks.clone(),
            graph: self.params,
            task_graphs,
            generation: generation.clone(),
            files,
        };
        let path = dir.join(HEADER_FILE);
        let json = serde_json::to_vec_pretty(&h).expect("header serialises");
        raap_schemas::write_atomic(&path, |f| std::io::Write::write_all(f, &json)).map_err(IndexError::io(&path))?;
        // Older generations are unreachable now; a failure to remove one only wastes disk.
        for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with("gen-")
                && name != generation
                && let Err(err) = std::fs::remove_dir_all(e.path())
            {
                tracing::warn!(path = %e.path().display(), %err, "could not remove an old index generation");
            }
        }
        Ok(h)
    }
}
