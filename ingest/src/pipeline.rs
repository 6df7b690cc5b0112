//! Candidate → validated [`MemoryEntry`], in batches: direction fit, segmentation, crop, embedding, PNG
//! encoding, then the memory folder. One bad candidate becomes a reject record; the batch goes on.

use std::collections::HashSet;
use std::path::Path;
use std::time::Instant;

use image::{GrayImage, RgbImage};
use raap_formats::{Candidate, EpisodeError};
use raap_models::{ImageEncoder, ModelError, Segmenter, TextEncoder};
use raap_schemas::{MemoryEntry, MemoryMeta, entry_id, task_key};
use rayon::prelude::*;

use crate::embed::embed_crops;
use crate::output::{MemoryOut, OutputError, RejectRecord};
use crate::summary::{Summary, timed};
use raap_geometry::crop::{CropParams, ObjectCrop, binarize, crop_from_hint, crop_from_mask, nonzero};
use raap_geometry::direction::{DirectionFit, DirectionParams, fit_direction};
use raap_geometry::png;

/// The three models ingest runs.
pub struct Models {
    pub segmenter: Box<dyn Segmenter>,
    pub image: Box<dyn ImageEncoder>,
    pub text: Box<dyn TextEncoder>,
}

#[derive(Debug, Clone)]
pub struct IngestOptions {
    pub direction: DirectionParams,
    pub crop: CropParams,
    /// Candidates read, segmented and embedded together.
    pub batch: usize,
    /// Entries per Parquet part; each part is committed (manifest rewritten) when full, so a crash loses at
    /// most one part's work.
    pub part_rows: usize,
    /// Also store the full frame PNG in each entry.
    pub full_frame: bool,
    /// For the summary.
    pub source_label: String,
    pub input_label: String,
}

impl Default for IngestOptions {
    fn default() -> Self {
        Self {
            direction: DirectionParams::default(),
            crop: CropParams::default(),
            batch: 16,
            part_rows: 512,
            full_frame: false,
            source_label: String::new(),
            input_label: String::new(),
        }
    }
}

/// The message already holds the cause (and the file): no `source`, so `{:#}` chains print it once.
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    #[error("memory folder: {0}")]
    Output(OutputError),
}

impl From<OutputError> for IngestError {
    fn from(e: OutputError) -> Self {
        IngestError::Output(e)
    }
}

struct Work {
    c: Candidate,
    id: String,
    fit: DirectionFit,
    /// Foreground: frame-sized, or hint-box-sized when the candidate has a crop hint.
    fg: Option<GrayImage>,
    crop: Option<ObjectCrop>,
    embedding: Vec<f32>,
}

/// Runs candidates (a formats reader's output) into the memory at `memory`. `total` sizes the progress bar.
pub fn ingest(
    candidates: impl IntoIterator<Item = Result<Candidate, EpisodeError>>,
    total: Option<u64>,
    models: &Models,
    memory: &Path,
    opts: &IngestOptions,
) -> Result<Summary, IngestError> {
    let start = Instant::now();
    let meta = MemoryMeta::new(models.image.info(), Some(models.text.info()));
    let mut out = MemoryOut::open(memory, &meta, opts.part_rows)?;
    let mut sum = Summary {
        source: opts.source_label.clone(),
        input: opts.input_label.clone(),
        memory: memory.display().to_string(),
        segmenter: models.segmenter.info().id,
        embedding_model: meta.embedding_model.id.clone(),
        ..Default::default()
    };
    if !out.stale_tasks.is_empty() {
        // The memory's task table came from another text model: embed its texts again with this one.
        let stale = std::mem::take(&mut out.stale_tasks);
        let texts: Vec<&str> = stale.iter().map(String::as_str).collect();
        tracing::warn!(n = texts.len(), "re-embedding the memory's task texts with {}", models.text.info().id);
        match timed(&mut sum.stages.text_s, || out.tasks.add(models.text.as_ref(), &texts)) {
            Ok(n) => sum.tasks_added += n,
            Err(e) => tracing::warn!(error = %e, "could not re-embed the old task texts; they are left out"),
        }
    }
    let pb = match total {
        Some(n) => raap_cli::bar(n, "episodes"),
        None => raap_cli::spinner("episodes"),
    };
    let mut episodes = HashSet::new();
    let mut iter = candidates.into_iter();
    loop {
        let mut batch = Vec::with_capacity(opts.batch);
        timed(&mut sum.stages.read_s, || batch.extend(iter.by_ref().take(opts.batch.max(1))));
        if batch.is_empty() {
            break;
        }
        pb.inc(batch.len() as u64);
        run_batch(batch, models, opts, &mut out, &mut sum, &mut episodes)?;
    }
    timed(&mut sum.stages.write_s, || out.commit())?;
    pb.finish_and_clear();
    sum.episodes_read = episodes.len();
    sum.entries_written = out.written();
    sum.memory_rows = out.rows_before() + out.written();
    sum.finish(start.elapsed());
    Ok(sum)
}

fn reject(out: &mut MemoryOut, sum: &mut Summary, c: &Candidate, kind: String, field: &str, reason: String) {
    tracing::warn!(episode = %c.episode_path, frame = c.frame_index, %kind, %reason, "rejected");
    sum.count_reject(&kind);
    out.reject(RejectRecord {
        path: c.episode_path.clone(),
        episode_id: Some(c.episode_id.clone()),
        frame_index: Some(c.frame_index),
        kind,
        field: field.into(),
        reason,
    });
}

fn run_batch(
    batch: Vec<Result<Candidate, EpisodeError>>,
    models: &Models,
    opts: &IngestOptions,
    out: &mut MemoryOut,
    sum: &mut Summary,
    episodes: &mut HashSet<String>,
) -> Result<(), IngestError> {
    // Dedupe and fit directions first: both are cheap and spare the models the candidates they drop.
    let mut work = Vec::new();
    let mut crop_s = 0.0;
    timed(&mut crop_s, || {
        for r in batch {
            let c = match r {
                Ok(c) => c,
                Err(e) => {
                    tracing::warn!(path = %e.path, field = %e.field, reason = %e.reason, "unreadable episode");
                    episodes.insert(e.path.clone());
                    let kind = format!("read: {}", e.field);
                    sum.count_reject(&kind);
                    out.reject(RejectRecord {
                        path: e.path,
                        episode_id: None,
                        frame_index: None,
                        kind,
                        field: e.field,
                        reason: e.reason,
                    });
                    continue;
                }
            };
            episodes.insert(c.episode_path.clone());
            sum.candidates += 1;
            out.touch(&c.episode_path, Some(&c.episode_id));
            let id = entry_id(c.source, &c.episode_id, c.frame_index);
            if out.is_known(&id) || work.iter().any(|w: &Work| w.id == id) {
                sum.skipped_duplicates += 1;
                continue;
            }
            match fit_direction(&c.trajectory_px, &opts.direction) {
                Ok(fit) => work.push(Work { c, id, fit, fg: None, crop: None, embedding: Vec::new() }),
                Err(e) => {
                    let kind = format!("direction: {}", e.kind());
                    reject(out, sum, &c, kind, "trajectory_px", e.to_string());
                }
            }
        }
    });
    sum.stages.crop_s += crop_s;

    // Segment (the model is one session behind a lock: sequential), only where the dataset has no mask.
    let mut kept = Vec::with_capacity(work.len());
    for mut w in work {
        let fg = match (&w.c.mask, w.c.crop_hint) {
            (Some(m), None) => Ok(nonzero(m)),
            (Some(m), Some(h)) => Ok(nonzero(&cut_gray(m, h))),
            (None, hint) => {
                let region = hint.map(|h| cut_rgb(&w.c.frame, h));
                let img = region.as_ref().unwrap_or(&w.c.frame);
                if img.width() == 0 || img.height() == 0 {
                    Err(("crop: bad_crop_hint".to_string(), format!("crop hint {hint:?} is empty in the frame")))
                } else {
                    sum.segmented += 1;
                    timed(&mut sum.stages.segment_s, || models.segmenter.segment(img))
                        .map(|p| binarize(&p, opts.crop.threshold))
                        .map_err(|e| ("segment: model".to_string(), e.to_string()))
                }
            }
        };
        match fg {
            Ok(fg) => {
                w.fg = Some(fg);
                kept.push(w);
            }
            Err((kind, reason)) => reject(out, sum, &w.c, kind, "frame", reason),
        }
    }

    // Components and crops: independent per candidate, so in parallel.
    let t = Instant::now();
    let crops: Vec<_> = kept
        .par_iter()
        .map(|w| {
            let contact = w.c.trajectory_px[0];
            let fg = w.fg.as_ref().expect("set above");
            match w.c.crop_hint {
                Some(h) => crop_from_hint(&w.c.frame, h, fg, contact),
                None => crop_from_mask(&w.c.frame, fg, contact, &opts.crop),
            }
        })
        .collect();
    let mut cropped = Vec::with_capacity(kept.len());
    for (mut w, r) in kept.into_iter().zip(crops) {
        match r {
            Ok(c) => {
                w.crop = Some(c);
                w.fg = None;
                cropped.push(w);
            }
            Err(e) => reject(out, sum, &w.c, format!("crop: {}", e.kind()), "mask", e.to_string()),
        }
    }
    sum.stages.crop_s += t.elapsed().as_secs_f64();

    // Embed the crops together; if the batch fails, find the culprit one by one.
    if cropped.is_empty() {
        return Ok(());
    }
    sum.embedded += cropped.len();
    let embedded = timed(&mut sum.stages.embed_s, || embed_all(models.image.as_ref(), &cropped, opts.batch));
    let mut ready = Vec::with_capacity(cropped.len());
    for (mut w, r) in cropped.into_iter().zip(embedded) {
        match r {
            Ok(e) => {
                w.embedding = e;
                ready.push(w);
            }
            Err(e) => reject(out, sum, &w.c, "embed: model".into(), "crop_png", e.to_string()),
        }
    }

    // New task texts (MiniLM); a failure here is a model problem, not a candidate's.
    let tasks: Vec<&str> = ready.iter().map(|w| w.c.task.as_str()).collect();
    let tasks_added = timed(&mut sum.stages.text_s, || out.tasks.add(models.text.as_ref(), &tasks));
    match tasks_added {
        Ok(n) => sum.tasks_added += n,
        Err(e) => {
            for w in &ready {
                reject(out, sum, &w.c, "embed: text model".into(), "task", e.to_string());
            }
            ready.clear();
        }
    }

    // PNG encoding and validation, in parallel.
    let dim = models.image.dim();
    let model_id = models.image.info().id;
    let t = Instant::now();
    let entries: Vec<_> = ready.par_iter().map(|w| to_entry(w, &model_id, dim, opts.full_frame)).collect();
    sum.stages.encode_s += t.elapsed().as_secs_f64();
    for (w, r) in ready.iter().zip(entries) {
        match r {
            Ok(entry) => {
                if out.push(entry) {
                    timed(&mut sum.stages.write_s, || out.commit())?;
                }
            }
            Err((field, reason)) => reject(out, sum, &w.c, format!("invalid: {field}"), &field, reason),
        }
    }
    Ok(())
}

fn embed_all(enc: &dyn ImageEncoder, ws: &[Work], batch: usize) -> Vec<Result<Vec<f32>, ModelError>> {
    let crops: Vec<&RgbImage> = ws.iter().map(|w| &w.crop.as_ref().expect("cropped").crop).collect();
    match embed_crops(enc, &crops, batch) {
        Ok(all) => all.into_iter().map(Ok).collect(),
        Err(_) if crops.len() > 1 => crops.iter().map(|c| embed_crops(enc, &[c], 1).map(|mut v| v.remove(0))).collect(),
        Err(e) => vec![Err(e)],
    }
}

fn cut_rgb(img: &RgbImage, [x0, y0, x1, y1]: [u32; 4]) -> RgbImage {
    let (x1, y1) = (x1.min(img.width()), y1.min(img.height()));
    image::imageops::crop_imm(img, x0, y0, x1.saturating_sub(x0), y1.saturating_sub(y0)).to_image()
}

fn cut_gray(img: &GrayImage, [x0, y0, x1, y1]: [u32; 4]) -> GrayImage {
    let (x1, y1) = (x1.min(img.width()), y1.min(img.height()));
    image::imageops::crop_imm(img, x0, y0, x1.saturating_sub(x0), y1.saturating_sub(y0)).to_image()
}

fn to_entry(w: &Work, model_id: &str, dim: usize, full_frame: bool) -> Result<MemoryEntry, (String, String)> {
    let c = &w.c;
    let crop = w.crop.as_ref().expect("cropped");
    fn png_err(field: &'static str) -> impl Fn(image::ImageError) -> (String, String) {
        move |e| (field.to_string(), format!("PNG encoding: {e}"))
    }
    let entry = MemoryEntry {
        entry_id: w.id.clone(),
        source: c.source,
        episode_id: c.episode_id.clone(),
        frame_index: c.frame_index,
        task: c.task.clone(),
        task_key: task_key(&c.task),
        object_category: c.object_category.clone(),
        crop_png: png::encode(&crop.crop).map_err(png_err("crop_png"))?,
        crop_box: crop.crop_box,
        mask_png: Some(png::encode(&crop.mask).map_err(png_err("mask_png"))?),
        contact_frame_px: c.trajectory_px[0],
        contact_crop_px: crop.contact_crop_px,
        direction: w.fit.direction,
        trajectory_px: c.trajectory_px.clone(),
        embedding: w.embedding.clone(),
        embedding_model: model_id.to_string(),
        frame_png: if full_frame { Some(png::encode(&c.frame).map_err(png_err("frame_png"))?) } else { None },
        depth_png: c.depth_mm.as_ref().map(png::encode).transpose().map_err(png_err("depth_png"))?,
        intrinsics: c.intrinsics,
        world_from_camera: c.world_from_camera,
    };
    entry.validate(dim).map_err(|e| match e.root() {
        raap_schemas::SchemaError::Invalid { field, reason, .. } => (field.to_string(), reason.clone()),
        other => ("entry".to_string(), other.to_string()),
    })?;
    Ok(entry)
}
