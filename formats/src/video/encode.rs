//! Encoding: RGB → H.264 or AV1 MP4 (or MPEG-4 part 2), depth → FFV1 gray16le AVI. Atomic: FFmpeg writes a
//! hidden temp file beside the target, which is fsynced and renamed only once the trailer is written.

use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use ffmpeg_next::format::Pixel;
use ffmpeg_next::software::scaling;
use ffmpeg_next::util::error::EAGAIN;
use ffmpeg_next::{Dictionary, Error as FfError, Packet, Rational, codec, encoder, format, frame};
use image::RgbImage;

use super::{VideoError, init};
use crate::candidate::DepthMm;

/// The codec of an RGB MP4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum VideoCodec {
    /// libx264 (MPEG-4 part 2 where this FFmpeg lacks it): DROID raw, HOI4D, older LeRobot ports.
    #[default]
    H264,
    /// libsvtav1, yuv420p, even sizes of at least 64×64 (SVT-AV1's minimum): LeRobot's own encoder default.
    Av1,
}

/// Encoder settings for [`write_rgb_mp4_with`]. `crf` is the constant rate factor (x264: 0 = lossless, 17 ≈
/// visually lossless; SVT-AV1: 0–63); `preset` trades speed for size (x264 names such as `veryfast`,
/// SVT-AV1 numbers 0–13). `gop` is the keyframe interval (`None`: the encoder's). Ignored by the MPEG-4
/// part 2 fallback except `crf`, which maps onto its quantiser.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mp4Options {
    pub codec: VideoCodec,
    pub crf: u8,
    pub preset: String,
    pub gop: Option<u32>,
}

impl Default for Mp4Options {
    fn default() -> Self {
        Mp4Options { codec: VideoCodec::H264, crf: 17, preset: "veryfast".into(), gop: None }
    }
}

impl Mp4Options {
    /// What LeRobot's `encode_video_frames` uses: libsvtav1, CRF 30, a keyframe every 2 frames (cheap seeks
    /// into shared files); preset 12 (fastest) rather than LeRobot's default, for quick fixtures.
    pub fn lerobot_av1() -> Self {
        Mp4Options { codec: VideoCodec::Av1, crf: 30, preset: "12".into(), gop: Some(2) }
    }
}

/// Writes `frames` (all one size) as an MP4 at `fps`. H.264 via libx264 when this FFmpeg has it, else
/// MPEG-4 part 2. Even sizes use yuv420p (what players expect); libx264 keeps odd sizes exact with
/// yuv444p; the MPEG-4 fallback pads odd sizes by one replicated row/column.
pub fn write_rgb_mp4(path: &Path, frames: &[RgbImage], fps: f64) -> Result<(), VideoError> {
    write_rgb_mp4_with(path, frames, fps, &Mp4Options::default())
}

/// [`write_rgb_mp4`] with explicit encoder settings.
pub fn write_rgb_mp4_with(path: &Path, frames: &[RgbImage], fps: f64, opts: &Mp4Options) -> Result<(), VideoError> {
    init();
    let (w, h) = check_frames(path, frames.iter().map(|f| f.dimensions()), fps)?;
    let odd = w % 2 == 1 || h % 2 == 1;
    let invalid = |reason: &str| VideoError::InvalidInput { path: path.to_path_buf(), reason: reason.into() };
    let chosen = match opts.codec {
        VideoCodec::Av1 if odd || w < 64 || h < 64 => {
            return Err(invalid("AV1 (libsvtav1, yuv420p) needs an even frame size of at least 64x64"));
        }
        VideoCodec::Av1 => {
            Some(encoder::find_by_name("libsvtav1").ok_or_else(|| invalid("this FFmpeg has no libsvtav1 encoder"))?)
        }
        VideoCodec::H264 => encoder::find_by_name("libx264"),
    };
    let (codec, name, pix, (ew, eh)) = match chosen {
        Some(c) if opts.codec == VideoCodec::Av1 => (c, "libsvtav1", Pixel::YUV420P, (w, h)),
        Some(c) if odd => (c, "libx264", Pixel::YUV444P, (w, h)),
        Some(c) => (c, "libx264", Pixel::YUV420P, (w, h)),
        None => {
            let c = encoder::find(codec::Id::MPEG4).ok_or_else(|| VideoError::InvalidInput {
                path: path.to_path_buf(),
                reason: "this FFmpeg has neither libx264 nor the MPEG-4 part 2 encoder".into(),
            })?;
            (c, "mpeg4", Pixel::YUV420P, (w + w % 2, h + h % 2))
        }
    };
    let mut dict = Dictionary::new();
    if name != "mpeg4" {
        dict.set("crf", &opts.crf.to_string());
        dict.set("preset", &opts.preset);
    }
    let mut scaler = scaling::Context::get(Pixel::RGB24, ew, eh, pix, ew, eh, scaling::Flags::BILINEAR)
        .map_err(|source| VideoError::Encode { path: path.to_path_buf(), codec: name, source })?;
    let spec =
        StreamSpec { container: "mp4", codec, codec_name: name, pix, width: ew, height: eh, fps, gop: opts.gop, dict };
    let quant = (name == "mpeg4").then(|| (i32::from(opts.crf) / 6).clamp(2, 31));
    write_stream(path, spec, quant, frames.len(), |i, out| {
        let mut rgb = frame::Video::new(Pixel::RGB24, ew, eh);
        fill_rgb(&frames[i], &mut rgb);
        scaler.run(&rgb, out).map_err(|source| VideoError::Encode { path: path.to_path_buf(), codec: name, source })
    })
}

/// Writes 16-bit depth frames (mm) losslessly: FFV1, gray16le, in AVI. Reading back gives the same values.
pub fn write_gray16_avi(path: &Path, frames: &[DepthMm], fps: f64) -> Result<(), VideoError> {
    init();
    let (w, h) = check_frames(path, frames.iter().map(|f| f.dimensions()), fps)?;
    let codec = encoder::find_by_name("ffv1").ok_or_else(|| VideoError::InvalidInput {
        path: path.to_path_buf(),
        reason: "this FFmpeg has no FFV1 encoder".into(),
    })?;
    let spec = StreamSpec {
        container: "avi",
        codec,
        codec_name: "ffv1",
        pix: Pixel::GRAY16LE,
        width: w,
        height: h,
        fps,
        gop: None,
        dict: Dictionary::new(),
    };
    write_stream(path, spec, None, frames.len(), |i, out| {
        let stride = out.stride(0);
        let data = out.data_mut(0);
        for (y, row) in frames[i].as_raw().chunks_exact(w as usize).enumerate() {
            let dst = &mut data[y * stride..y * stride + 2 * w as usize];
            for (d, v) in dst.chunks_exact_mut(2).zip(row) {
                d.copy_from_slice(&v.to_le_bytes());
            }
        }
        Ok(())
    })
}

fn check_frames(path: &Path, mut dims: impl Iterator<Item = (u32, u32)>, fps: f64) -> Result<(u32, u32), VideoError> {
    let invalid = |reason: String| VideoError::InvalidInput { path: path.to_path_buf(), reason };
    if !(fps.is_finite() && fps > 0.0) {
        return Err(invalid(format!("fps must be finite and positive, got {fps}")));
    }
    let first = dims.next().ok_or_else(|| invalid("no frames to write".into()))?;
    if first.0 == 0 || first.1 == 0 {
        return Err(invalid(format!("frame size {}x{} is empty", first.0, first.1)));
    }
    if let Some((i, d)) = dims.enumerate().find(|(_, d)| *d != first) {
        return Err(invalid(format!("frame {} is {}x{}, frame 0 is {}x{}", i + 1, d.0, d.1, first.0, first.1)));
    }
    Ok(first)
}

/// Copies an RGB image into a frame, replicating the last row/column where the frame is larger (padding).
fn fill_rgb(img: &RgbImage, out: &mut frame::Video) {
    let (w, h) = img.dimensions();
    let (fw, fh) = (out.width(), out.height());
    let stride = out.stride(0);
    let data = out.data_mut(0);
    for y in 0..fh {
        let src_row = &img.as_raw()[(y.min(h - 1) * w * 3) as usize..][..(w * 3) as usize];
        let dst = &mut data[y as usize * stride..][..(fw * 3) as usize];
        dst[..src_row.len()].copy_from_slice(src_row);
        for x in w..fw {
            let px = ((w - 1) * 3) as usize;
            dst[(x * 3) as usize..(x * 3 + 3) as usize].copy_from_slice(&src_row[px..px + 3]);
        }
    }
}

struct StreamSpec<'d> {
    container: &'static str,
    codec: ffmpeg_next::Codec,
    codec_name: &'static str,
    pix: Pixel,
    width: u32,
    height: u32,
    fps: f64,
    gop: Option<u32>,
    dict: Dictionary<'d>,
}

/// Opens the muxer on a temp path, encodes `n` frames produced by `make`, writes the trailer, then renames.
fn write_stream<F>(path: &Path, spec: StreamSpec<'_>, quant: Option<i32>, n: usize, make: F) -> Result<(), VideoError>
where
    F: FnMut(usize, &mut frame::Video) -> Result<(), VideoError>,
{
    let tmp = temp_path(path)?;
    let result = encode_to(&tmp, path, spec, quant, n, make).and_then(|()| {
        let io = |source| VideoError::Io { path: path.to_path_buf(), source };
        File::open(&tmp).and_then(|f| f.sync_all()).map_err(io)?;
        fs::rename(&tmp, path).map_err(io)
    });
    if result.is_err() {
        // Best effort: the encode error matters more than a failed cleanup.
        let _ = fs::remove_file(&tmp);
    }
    result
}

fn encode_to<F>(
    tmp: &Path,
    path: &Path,
    spec: StreamSpec<'_>,
    quant: Option<i32>,
    n: usize,
    mut make: F,
) -> Result<(), VideoError>
where
    F: FnMut(usize, &mut frame::Video) -> Result<(), VideoError>,
{
    let name = spec.codec_name;
    let err = |source: FfError| VideoError::Encode { path: path.to_path_buf(), codec: name, source };
    let mut octx = format::output_as(tmp, spec.container).map_err(err)?;
    let global_header = octx.format().flags().contains(format::Flags::GLOBAL_HEADER);
    let rate = Rational::from(spec.fps);
    let time_base = rate.invert();
    let mut enc = codec::context::Context::new_with_codec(spec.codec).encoder().video().map_err(err)?;
    enc.set_width(spec.width);
    enc.set_height(spec.height);
    enc.set_format(spec.pix);
    enc.set_time_base(time_base);
    enc.set_frame_rate(Some(rate));
    if let Some(g) = spec.gop {
        enc.set_gop(g);
    }
    let mut flags = codec::Flags::empty();
    if let Some(q) = quant {
        // MPEG-4 part 2 has no CRF: a fixed quantiser (2 = best) through qscale, in lambda units.
        const FF_QP2LAMBDA: i32 = 118;
        flags |= codec::Flags::QSCALE;
        enc.set_global_quality(q * FF_QP2LAMBDA);
    }
    if global_header {
        flags |= codec::Flags::GLOBAL_HEADER;
    }
    if spec.gop.is_some() {
        // Closed GOPs: libsvtav1 otherwise makes forward key frames, which are no sync samples in the MP4, so
        // a reader's seek falls back to the file's first frame (the `ffmpeg -g N` command line gets real key
        // frames, as LeRobot's files have).
        flags |= codec::Flags::CLOSED_GOP;
    }
    enc.set_flags(flags);
    let mut enc = enc.open_with(spec.dict).map_err(err)?;
    {
        let mut ost = octx.add_stream(spec.codec).map_err(err)?;
        ost.set_parameters(&enc);
        ost.set_time_base(time_base);
        ost.set_avg_frame_rate(rate);
    }
    octx.write_header().map_err(err)?;
    let ost_time_base = octx.stream(0).expect("stream 0 added above").time_base();
    let mut packet = Packet::empty();
    let mut drain = |enc: &mut encoder::Video, octx: &mut format::context::Output| -> Result<(), VideoError> {
        loop {
            match enc.receive_packet(&mut packet) {
                Ok(()) => {
                    packet.set_stream(0);
                    packet.rescale_ts(time_base, ost_time_base);
                    packet.write_interleaved(octx).map_err(err)?;
                }
                Err(FfError::Other { errno }) if errno == EAGAIN => return Ok(()),
                Err(FfError::Eof) => return Ok(()),
                Err(e) => return Err(err(e)),
            }
        }
    };
    for i in 0..n {
        // A fresh frame each time: the encoder may still reference the previous one's buffer.
        let mut out = frame::Video::new(spec.pix, spec.width, spec.height);
        make(i, &mut out)?;
        out.set_pts(Some(i as i64));
        enc.send_frame(&out).map_err(err)?;
        drain(&mut enc, &mut octx)?;
    }
    enc.send_eof().map_err(err)?;
    drain(&mut enc, &mut octx)?;
    octx.write_trailer().map_err(err)?;
    Ok(())
}

/// A hidden temp name beside the target, unique per process and call (same scheme as `write_atomic`).
fn temp_path(path: &Path) -> Result<PathBuf, VideoError> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .ok_or_else(|| VideoError::InvalidInput { path: path.to_path_buf(), reason: "not a file path".into() })?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    Ok(path.with_file_name(format!(".{}.{}.{n}.tmp", name.to_string_lossy(), std::process::id())))
}
