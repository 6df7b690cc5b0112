//! What a run did: counts, rejects by reason, throughput and time per stage.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use serde::Serialize;

/// Seconds spent per stage. Model stages: `segment`, `embed`, `text`; the rest is decode, CPU work and I/O.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageTimes {
    /// Reading and decoding episodes (the formats reader: file I/O, TFRecord/HDF5/video/JPEG decoding).
    pub read_s: f64,
    /// Segmenter inference.
    pub segment_s: f64,
    /// Direction fit, thresholding, connected components and cropping.
    pub crop_s: f64,
    /// Image-encoder inference (with its preprocessing).
    pub embed_s: f64,
    /// Text-encoder inference for new task texts.
    pub text_s: f64,
    /// PNG encoding and entry validation.
    pub encode_s: f64,
    /// Parquet parts, task table, manifest and rejects file.
    pub write_s: f64,
}

impl StageTimes {
    pub fn model_s(&self) -> f64 {
        self.segment_s + self.embed_s + self.text_s
    }

    pub fn non_model_s(&self) -> f64 {
        self.read_s + self.crop_s + self.encode_s + self.write_s
    }
}

/// Times a closure into one stage.
pub fn timed<T>(slot: &mut f64, f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let out = f();
    *slot += t.elapsed().as_secs_f64();
    out
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Summary {
    pub source: String,
    pub input: String,
    pub memory: String,
    pub segmenter: String,
    pub embedding_model: String,
    /// Distinct episode paths seen (readable or not).
    pub episodes_read: usize,
    /// Candidates the reader produced (one per contact event).
    pub candidates: usize,
    pub entries_written: usize,
    pub skipped_duplicates: usize,
    /// Frames the segmenter ran on, crops the image encoder embedded.
    pub segmented: usize,
    pub embedded: usize,
    pub rejected: usize,
    pub rejected_by_reason: BTreeMap<String, usize>,
    pub tasks_added: usize,
    /// Rows in the memory after the run.
    pub memory_rows: usize,
    pub elapsed_s: f64,
    pub episodes_per_s: f64,
    pub entries_per_s: f64,
    pub stages: StageTimes,
    pub model_s: f64,
    pub non_model_s: f64,
    /// `non_model_s / model_s` (the goal: at most 0.10).
    pub non_model_over_model: f64,
}

impl Summary {
    pub fn finish(&mut self, elapsed: Duration) {
        self.elapsed_s = elapsed.as_secs_f64();
        let per = |n: usize| if self.elapsed_s > 0.0 { n as f64 / self.elapsed_s } else { 0.0 };
        self.episodes_per_s = per(self.episodes_read);
        self.entries_per_s = per(self.entries_written);
        self.model_s = self.stages.model_s();
        self.non_model_s = self.stages.non_model_s();
        self.non_model_over_model = if self.model_s > 0.0 { self.non_model_s / self.model_s } else { 0.0 };
    }

    pub fn count_reject(&mut self, kind: &str) {
        self.rejected += 1;
        *self.rejected_by_reason.entry(kind.to_string()).or_default() += 1;
    }

    /// The human-readable form.
    pub fn render(&self) -> String {
        let s = &self.stages;
        let mut out = format!(
            "{} {} -> {}\n  episodes read      {}\n  candidates         {}\n  entries written    {}\n  \
             skipped duplicates {}\n  rejected           {}\n",
            self.source,
            self.input,
            self.memory,
            self.episodes_read,
            self.candidates,
            self.entries_written,
            self.skipped_duplicates,
            self.rejected
        );
        for (k, n) in &self.rejected_by_reason {
            out += &format!("    {n:>5}  {k}\n");
        }
        out += &format!(
            "  memory rows        {} ({} new task texts)\n  time {:.2} s: {:.2} episodes/s, {:.2} entries/s\n",
            self.memory_rows, self.tasks_added, self.elapsed_s, self.episodes_per_s, self.entries_per_s
        );
        out += &format!(
            "  stages (s): read {:.3} | segment {:.3} | crop {:.3} | embed {:.3} | text {:.3} | encode {:.3} | \
             write {:.3}\n  model {:.3} s, everything else {:.3} s ({:.1}% of model time)\n",
            s.read_s,
            s.segment_s,
            s.crop_s,
            s.embed_s,
            s.text_s,
            s.encode_s,
            s.write_s,
            self.model_s,
            self.non_model_s,
            100.0 * self.non_model_over_model
        );
        out
    }
}
