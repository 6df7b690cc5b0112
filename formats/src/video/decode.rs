//! Decoding: demux the best video stream, decode in order, convert only the frames asked for.

use std::ops::Range;
use std::path::Path;

use ffmpeg_next::format::Pixel;
use ffmpeg_next::software::scaling;
use ffmpeg_next::util::error::EAGAIN;
use ffmpeg_next::{Error as FfError, codec, frame, media};
use image::RgbImage;

use super::{VideoError, init};
use crate::candidate::DepthMm;

/// What the container says about a video stream, without decoding it.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoInfo {
    pub width: u32,
    pub height: u32,
    /// Frame count from the container's index, when it has one (MP4 and AVI do).
    pub frame_count: Option<usize>,
    /// Average frame rate, frames per second, when known.
    pub fps: Option<f64>,
    /// FFmpeg's codec name, e.g. `h264`, `ffv1`, `av1`.
    pub codec: String,
    /// The stream's duration in seconds (else the container's), when known.
    pub duration_s: Option<f64>,
}

/// Stream metadata only; cheap (no decoding).
pub fn probe(path: &Path) -> Result<VideoInfo, VideoError> {
    init();
    let input = open(path)?;
    let stream = input.streams().best(media::Type::Video).ok_or_else(|| no_stream(path))?;
    let params = stream.parameters();
    let decoder = codec::context::Context::from_parameters(params)
        .and_then(|c| c.decoder().video())
        .map_err(|source| VideoError::Open { path: path.to_path_buf(), source })?;
    let frames = stream.frames();
    let duration_s = match stream.duration() {
        d if d > 0 => Some(d as f64 * f64::from(stream.time_base())),
        _ => (input.duration() > 0).then(|| input.duration() as f64 / f64::from(ffmpeg_next::ffi::AV_TIME_BASE)),
    };
    let rate = stream.avg_frame_rate();
    let fps = (rate.numerator() > 0 && rate.denominator() > 0).then(|| f64::from(rate));
    Ok(VideoInfo {
        width: decoder.width(),
        height: decoder.height(),
        frame_count: (frames > 0).then_some(frames as usize),
        fps,
        codec: decoder.id().name().to_string(),
        duration_s,
    })
}

/// Counts frames by decoding (exact even where the container's index is missing or wrong).
pub fn count_frames(path: &Path) -> Result<usize, VideoError> {
    decode_frames(path, 0..usize::MAX, |_, _| Ok(()))
}

/// Every frame as RGB. Memory grows with length × size: prefer [`read_rgb_frame`] for long full-HD videos.
pub fn read_rgb_frames(path: &Path) -> Result<Vec<RgbImage>, VideoError> {
    read_rgb_frame_range(path, 0..usize::MAX)
}

/// The frames with index in `range` (clipped to the video's end; an empty result is an error).
pub fn read_rgb_frame_range(path: &Path, range: Range<usize>) -> Result<Vec<RgbImage>, VideoError> {
    let mut out = Vec::new();
    let mut scaler: Option<(scaling::Context, Pixel, u32, u32)> = None;
    let start = range.start;
    let count = decode_frames(path, range, |f, _| {
        out.push(to_rgb(path, f, &mut scaler)?);
        Ok(())
    })?;
    if out.is_empty() {
        return Err(VideoError::FrameOutOfRange { path: path.to_path_buf(), index: start, count });
    }
    Ok(out)
}

/// One frame as RGB.
pub fn read_rgb_frame(path: &Path, index: usize) -> Result<RgbImage, VideoError> {
    Ok(read_rgb_frame_range(path, index..index.saturating_add(1))?.remove(0))
}

/// Every frame of a 16-bit gray (depth, mm) video.
pub fn read_gray16_frames(path: &Path) -> Result<Vec<DepthMm>, VideoError> {
    read_gray16_frame_range(path, 0..usize::MAX)
}

/// The 16-bit frames with index in `range` (clipped to the video's end; an empty result is an error).
pub fn read_gray16_frame_range(path: &Path, range: Range<usize>) -> Result<Vec<DepthMm>, VideoError> {
    let mut out = Vec::new();
    let start = range.start;
    let count = decode_frames(path, range, |f, _| {
        out.push(to_gray16(path, f)?);
        Ok(())
    })?;
    if out.is_empty() {
        return Err(VideoError::FrameOutOfRange { path: path.to_path_buf(), index: start, count });
    }
    Ok(out)
}

/// One 16-bit gray frame.
pub fn read_gray16_frame(path: &Path, index: usize) -> Result<DepthMm, VideoError> {
    Ok(read_gray16_frame_range(path, index..index.saturating_add(1))?.remove(0))
}

pub(super) fn open(path: &Path) -> Result<ffmpeg_next::format::context::Input, VideoError> {
    if !path.is_file() {
        let source = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        return Err(VideoError::Io { path: path.to_path_buf(), source });
    }
    ffmpeg_next::format::input(path).map_err(|source| VideoError::Open { path: path.to_path_buf(), source })
}

pub(super) fn no_stream(path: &Path) -> VideoError {
    VideoError::NoVideoStream { path: path.to_path_buf() }
}

/// Decodes the best video stream in order and calls `visit` for the frames whose index lies in `range`;
/// stops once past it. Returns how many frames were decoded. A video without frames is [`VideoError::Empty`].
fn decode_frames<F>(path: &Path, range: Range<usize>, mut visit: F) -> Result<usize, VideoError>
where
    F: FnMut(&frame::Video, usize) -> Result<(), VideoError>,
{
    init();
    let mut input = open(path)?;
    let stream = input.streams().best(media::Type::Video).ok_or_else(|| no_stream(path))?;
    let stream_index = stream.index();
    let mut decoder = codec::context::Context::from_parameters(stream.parameters())
        .and_then(|c| c.decoder().video())
        .map_err(|source| VideoError::Open { path: path.to_path_buf(), source })?;
    let mut next = 0usize;
    let mut decoded = frame::Video::empty();
    // Pulls every frame the decoder has ready; `true` once the range is done.
    let mut drain = |decoder: &mut ffmpeg_next::decoder::Video, next: &mut usize| -> Result<bool, VideoError> {
        loop {
            match decoder.receive_frame(&mut decoded) {
                Ok(()) => {
                    if range.contains(next) {
                        visit(&decoded, *next)?;
                    }
                    *next += 1;
                    if *next >= range.end {
                        return Ok(true);
                    }
                }
                Err(FfError::Other { errno }) if errno == EAGAIN => return Ok(false),
                Err(FfError::Eof) => return Ok(false),
                Err(source) => return Err(VideoError::Decode { path: path.to_path_buf(), frame: *next, source }),
            }
        }
    };
    for (stream, packet) in input.packets() {
        if stream.index() != stream_index {
            continue;
        }
        decoder.send_packet(&packet).map_err(|source| VideoError::Decode {
            path: path.to_path_buf(),
            frame: next,
            source,
        })?;
        if drain(&mut decoder, &mut next)? {
            return Ok(next);
        }
    }
    decoder.send_eof().map_err(|source| VideoError::Decode { path: path.to_path_buf(), frame: next, source })?;
    drain(&mut decoder, &mut next)?;
    if next == 0 {
        return Err(VideoError::Empty { path: path.to_path_buf() });
    }
    Ok(next)
}

pub(super) fn to_rgb(
    path: &Path,
    f: &frame::Video,
    scaler: &mut Option<(scaling::Context, Pixel, u32, u32)>,
) -> Result<RgbImage, VideoError> {
    let (w, h) = (f.width(), f.height());
    let mut rgb = frame::Video::empty();
    if f.format() == Pixel::RGB24 {
        rgb = f.clone();
    } else {
        // Rebuilt only if a stream changes size or format mid-way (rare, but legal).
        if !matches!(scaler, Some((_, fmt, sw, sh)) if *fmt == f.format() && *sw == w && *sh == h) {
            let ctx = scaling::Context::get(f.format(), w, h, Pixel::RGB24, w, h, scaling::Flags::BILINEAR)
                .map_err(|source| VideoError::Decode { path: path.to_path_buf(), frame: 0, source })?;
            *scaler = Some((ctx, f.format(), w, h));
        }
        let (ctx, ..) = scaler.as_mut().expect("scaler set above");
        ctx.run(f, &mut rgb).map_err(|source| VideoError::Decode { path: path.to_path_buf(), frame: 0, source })?;
    }
    let stride = rgb.stride(0);
    let data = rgb.data(0);
    let row = w as usize * 3;
    let mut buf = Vec::with_capacity(row * h as usize);
    for y in 0..h as usize {
        buf.extend_from_slice(&data[y * stride..y * stride + row]);
    }
    Ok(RgbImage::from_raw(w, h, buf).expect("buffer sized w*h*3"))
}

fn to_gray16(path: &Path, f: &frame::Video) -> Result<DepthMm, VideoError> {
    let big_endian = match f.format() {
        Pixel::GRAY16LE => false,
        Pixel::GRAY16BE => true,
        other => {
            return Err(VideoError::PixelFormat {
                path: path.to_path_buf(),
                found: format!("{other:?}"),
                expected: "16-bit gray (gray16le/gray16be)",
            });
        }
    };
    let (w, h) = (f.width() as usize, f.height() as usize);
    let stride = f.stride(0);
    let data = f.data(0);
    let mut buf = Vec::with_capacity(w * h);
    for y in 0..h {
        let row = &data[y * stride..y * stride + 2 * w];
        buf.extend(row.chunks_exact(2).map(|b| {
            let b = [b[0], b[1]];
            if big_endian { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) }
        }));
    }
    Ok(DepthMm::from_raw(w as u32, h as u32, buf).expect("buffer sized w*h"))
}
