//! Video files through FFmpeg (the `ffmpeg-next` bindings on the system's libav*, Debian 12: FFmpeg 5.1).
//!
//! - RGB: any codec FFmpeg decodes (DROID's H.264 MP4s, HOI4D's `align_rgb/image.mp4`, LeRobot's AV1 chunks),
//!   converted to RGB24 with swscale; by frame index or by presentation time (seeking, for shared files).
//!   Written as H.264 (libx264) or AV1 (libsvtav1) in MP4, or MPEG-4 part 2 where libx264 is missing.
//! - Depth: 16-bit gray in millimetres. The reader accepts any codec whose decoded pixel format is 16-bit
//!   gray (`gray16le`/`gray16be`: FFV1, PNG-in-AVI, raw video, ...) and refuses others rather than invent mm
//!   from 8-bit samples. HOI4D's `align_depth/depth_video.avi` is documented only as "decoded with ffmpeg
//!   to 16-bit PNG"; its codec is not stated. The writer uses lossless FFV1 `gray16le` in AVI, so depth
//!   round-trips exactly.
//!
//! Frame indices count decoded frames in presentation order from 0. Reading one frame or a range decodes
//! the frames before it (codecs need them) but converts and keeps only the requested ones.

mod decode;
mod encode;
mod seek;

use std::path::{Path, PathBuf};
use std::sync::Once;

pub use decode::{
    VideoInfo, count_frames, probe, read_gray16_frame, read_gray16_frame_range, read_gray16_frames, read_rgb_frame,
    read_rgb_frame_range, read_rgb_frames,
};
pub use encode::{Mp4Options, VideoCodec, write_gray16_avi, write_rgb_mp4, write_rgb_mp4_with};
pub use seek::{read_rgb_frame_at, read_rgb_frames_at};

/// What went wrong reading or writing one video file; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    #[error("{}: cannot open as a video (missing, empty or corrupt): {source}", path.display())]
    Open { path: PathBuf, source: ffmpeg_next::Error },
    #[error("{}: no video stream", path.display())]
    NoVideoStream { path: PathBuf },
    #[error("{}: decoding failed at frame {frame}: {source}", path.display())]
    Decode { path: PathBuf, frame: usize, source: ffmpeg_next::Error },
    #[error("{}: the video holds no frames", path.display())]
    Empty { path: PathBuf },
    #[error("{}: frame {index} requested, the video has {count} frames", path.display())]
    FrameOutOfRange { path: PathBuf, index: usize, count: usize },
    #[error("{}: decoded pixel format {found} where {expected} was expected", path.display())]
    PixelFormat { path: PathBuf, found: String, expected: &'static str },
    #[error("{}: encoding with {codec} failed: {source}", path.display())]
    Encode { path: PathBuf, codec: &'static str, source: ffmpeg_next::Error },
    #[error("{}: no frame within the tolerance of {time:.4} s (nearest frames at {before:?} s and {after:?} s)", path.display())]
    NoFrameAt { path: PathBuf, time: f64, before: Option<f64>, after: Option<f64> },
    #[error("{}: {reason}", path.display())]
    InvalidInput { path: PathBuf, reason: String },
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
}

impl VideoError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            VideoError::Open { path, .. }
            | VideoError::NoVideoStream { path }
            | VideoError::Decode { path, .. }
            | VideoError::Empty { path }
            | VideoError::FrameOutOfRange { path, .. }
            | VideoError::NoFrameAt { path, .. }
            | VideoError::PixelFormat { path, .. }
            | VideoError::Encode { path, .. }
            | VideoError::InvalidInput { path, .. }
            | VideoError::Io { path, .. } => path,
        }
    }
}

/// Registers FFmpeg once per process and keeps its own log quiet: failures come back as [`VideoError`]s.
fn init() {
    static INIT: Once = Once::new();
    INIT.call_once(|| {
        // `init` only fails on FFmpeg builds without any registered device; nothing here depends on that.
        let _ = ffmpeg_next::init();
        ffmpeg_next::util::log::set_level(ffmpeg_next::util::log::Level::Fatal);
    });
}

#[cfg(test)]
mod tests;
