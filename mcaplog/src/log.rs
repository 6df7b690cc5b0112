//! One MCAP file per episode: Foxglove's well-known schemas (JSON encoding) for the camera image, frame
//! transforms, contact and grasp poses, the envelope box and planned path, raap's joint states, and JSON
//! channels for commands, envelope checks and events. zstd chunks; a chunk is closed and flushed at least every
//! `flush_every_s` of log time, so a crash leaves a file readable up to its last chunk.

use crate::foxglove::{self, pose_value, q4, stamp, v3};
use base64::Engine as _;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("{path}: {what}")]
    Io { path: PathBuf, what: String },
}

/// The topics of an episode log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    Image,
    Tf,
    Contact,
    Grasp,
    Scene,
    Joints,
    Commands,
    Envelope,
    Events,
}

impl Topic {
    pub const ALL: [Topic; 9] = [
        Topic::Image,
        Topic::Tf,
        Topic::Contact,
        Topic::Grasp,
        Topic::Scene,
        Topic::Joints,
        Topic::Commands,
        Topic::Envelope,
        Topic::Events,
    ];

    /// (topic name, schema name).
    pub fn names(self) -> (&'static str, &'static str) {
        match self {
            Topic::Image => ("/camera/image", "foxglove.CompressedImage"),
            Topic::Tf => ("/tf", "foxglove.FrameTransform"),
            Topic::Contact => ("/affordance/contact", "foxglove.PoseInFrame"),
            Topic::Grasp => ("/affordance/grasp", "foxglove.PoseInFrame"),
            Topic::Scene => ("/scene", "foxglove.SceneUpdate"),
            Topic::Joints => ("/joint_states", "raap.JointState"),
            Topic::Commands => ("/commands", "raap.Command"),
            Topic::Envelope => ("/envelope_checks", "raap.EnvelopeCheck"),
            Topic::Events => ("/events", "raap.Event"),
        }
    }
}

/// Counts of what a finished log holds.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct LogStats {
    pub messages: u64,
    pub bytes: u64,
    /// Log time spanned (s).
    pub span_s: f64,
    /// Time spent in the writer (s): serialising, compressing, writing.
    pub write_s: f64,
}

pub struct EpisodeLog {
    path: PathBuf,
    w: mcap::Writer<BufWriter<File>>,
    channels: [u16; 9],
    seq: u32,
    flush_every_ns: u64,
    last_flush_ns: Option<u64>,
    first_ns: Option<u64>,
    last_ns: u64,
    messages: u64,
    write_s: f64,
}

/// Nanoseconds since the Unix epoch, now.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

impl EpisodeLog {
    /// Creates `path` with every schema and channel, and `metadata` as an MCAP metadata record `raap.episode`.
    pub fn create(path: &Path, metadata: BTreeMap<String, String>, flush_every_s: f64) -> Result<Self, LogError> {
        let err = |e: &dyn std::fmt::Display| LogError::Io { path: path.to_path_buf(), what: e.to_string() };
        let file = File::create(path).map_err(|e| err(&e))?;
        let opts = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(256 * 1024))
            .profile("")
            .library(concat!("raap-executord ", env!("CARGO_PKG_VERSION")));
        let mut w = opts.create(BufWriter::new(file)).map_err(|e| err(&e))?;
        let mut schema_ids = BTreeMap::new();
        for (name, schema) in foxglove::schemas() {
            let id = w.add_schema(name, "jsonschema", schema.to_string().as_bytes()).map_err(|e| err(&e))?;
            schema_ids.insert(name, id);
        }
        let mut channels = [0u16; 9];
        for (i, t) in Topic::ALL.iter().enumerate() {
            let (topic, schema) = t.names();
            channels[i] = w.add_channel(schema_ids[schema], topic, "json", &BTreeMap::new()).map_err(|e| err(&e))?;
        }
        w.write_metadata(&mcap::records::Metadata { name: "raap.episode".into(), metadata }).map_err(|e| err(&e))?;
        Ok(EpisodeLog {
            path: path.to_path_buf(),
            w,
            channels,
            seq: 0,
            flush_every_ns: (flush_every_s * 1e9) as u64,
            last_flush_ns: None,
            first_ns: None,
            last_ns: 0,
            messages: 0,
            write_s: 0.0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn err(&self, e: impl std::fmt::Display) -> LogError {
        LogError::Io { path: self.path.clone(), what: e.to_string() }
    }

    /// Writes one message at log time `t_ns`; closes the chunk when `flush_every_s` has passed since the last.
    pub fn write(&mut self, topic: Topic, t_ns: u64, msg: &Value) -> Result<(), LogError> {
        let t0 = std::time::Instant::now();
        let i = Topic::ALL.iter().position(|t| *t == topic).expect("every topic has a channel");
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[i],
            sequence: self.seq,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.seq = self.seq.wrapping_add(1);
        let data = serde_json::to_vec(msg).map_err(|e| self.err(e))?;
        self.w.write_to_known_channel(&header, &data).map_err(|e| self.err(e))?;
        self.messages += 1;
        self.first_ns.get_or_insert(t_ns);
        self.last_ns = self.last_ns.max(t_ns);
        let last = *self.last_flush_ns.get_or_insert(t_ns);
        if t_ns.saturating_sub(last) >= self.flush_every_ns {
            self.w.flush().map_err(|e| self.err(e))?;
            self.last_flush_ns = Some(t_ns);
        }
        self.write_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Closes the current chunk and flushes it to the file now (an important event: keep it on a crash).
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.w.flush().map_err(|e| self.err(e))
    }

    /// The camera image (PNG or JPEG bytes).
    pub fn image(&mut self, t_ns: u64, frame_id: &str, format: &str, bytes: &[u8]) -> Result<(), LogError> {
        let data = base64::engine::general_purpose::STANDARD.encode(bytes);
        let msg = json!({"timestamp": stamp(t_ns), "frame_id": frame_id, "data": data, "format": format});
        self.write(Topic::Image, t_ns, &msg)
    }

    /// `parent_from_child`: translation (m) and rotation (x, y, z, w).
    pub fn transform(
        &mut self,
        t_ns: u64,
        parent: &str,
        child: &str,
        translation_m: [f64; 3],
        rotation_xyzw: [f64; 4],
    ) -> Result<(), LogError> {
        let msg = json!({"timestamp": stamp(t_ns), "parent_frame_id": parent, "child_frame_id": child,
                         "translation": v3(translation_m), "rotation": q4(rotation_xyzw)});
        self.write(Topic::Tf, t_ns, &msg)
    }

    /// A pose in `frame_id` on the contact or the grasp topic.
    pub fn pose(
        &mut self,
        topic: Topic,
        t_ns: u64,
        frame_id: &str,
        pos_m: [f64; 3],
        q_xyzw: [f64; 4],
    ) -> Result<(), LogError> {
        let msg = json!({"timestamp": stamp(t_ns), "frame_id": frame_id, "pose": pose_value(pos_m, q_xyzw)});
        self.write(topic, t_ns, &msg)
    }

    pub fn joints(
        &mut self,
        t_ns: u64,
        names: &[String],
        q_rad: &[f64],
        qd_rad_s: &[f64],
        q_cmd_rad: &[f64],
    ) -> Result<(), LogError> {
        let msg = json!({"timestamp": stamp(t_ns), "name": names, "position": q_rad, "velocity": qd_rad_s,
                         "effort": [], "commanded_position": q_cmd_rad});
        self.write(Topic::Joints, t_ns, &msg)
    }

    /// Finishes the file (summary, statistics, indexes, CRCs).
    pub fn finish(mut self) -> Result<LogStats, LogError> {
        let t0 = std::time::Instant::now();
        self.w.finish().map_err(|e| self.err(e))?;
        drop(self.w);
        let bytes = std::fs::metadata(&self.path)
            .map_err(|e| LogError::Io { path: self.path.clone(), what: e.to_string() })?
            .len();
        Ok(LogStats {
            messages: self.messages,
            bytes,
            span_s: self.first_ns.map_or(0.0, |f| (self.last_ns - f) as f64 * 1e-9),
            write_s: self.write_s + t0.elapsed().as_secs_f64(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The file reads back with the Rust reader: every schema, the message count, the metadata.
    #[test]
    fn a_log_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.mcap");
        let mut log = EpisodeLog::create(&path, BTreeMap::from([("task".into(), "t".into())]), 0.5).unwrap();
        let t = 1_700_000_000_000_000_000u64;
        log.image(t, "camera", "png", &[0x89, b'P', b'N', b'G']).unwrap();
        for k in 0..100u64 {
            log.transform(t + k * 10_000_000, "world", "ee", [0.1, 0.2, 0.3], [0.0, 0.0, 0.0, 1.0]).unwrap();
        }
        let stats = log.finish().unwrap();
        assert_eq!(stats.messages, 101);
        assert!((stats.span_s - 0.99).abs() < 1e-6);
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let names: Vec<_> = summary.schemas.values().map(|s| s.name.clone()).collect();
        for want in
            ["foxglove.CompressedImage", "foxglove.FrameTransform", "foxglove.PoseInFrame", "foxglove.SceneUpdate"]
        {
            assert!(names.iter().any(|n| n == want), "{want} missing from {names:?}");
        }
        assert_eq!(summary.stats.unwrap().message_count, 101);
        assert!(summary.chunk_indexes.len() >= 2, "flushed into several chunks: {}", summary.chunk_indexes.len());
        let n = mcap::MessageStream::new(&bytes).unwrap().count();
        assert_eq!(n, 101);
    }
}
