//! Frames by presentation time: seek to the keyframe before the first time asked for, then decode forward.
//! For files shared by many episodes (LeRobot's video chunks), where an episode starts seconds in.

use std::path::Path;

use ffmpeg_next::format::Pixel;
use ffmpeg_next::software::scaling;
use ffmpeg_next::util::error::EAGAIN;
use ffmpeg_next::{Error as FfError, codec, frame, media};
use image::RgbImage;

use super::decode::{no_stream, open, to_rgb};
use super::{VideoError, init};

/// The RGB frames shown at `times_s` (seconds of presentation time, ascending): for each time, the decoded
/// frame whose timestamp is within `tolerance_s` of it. A time with no such frame (before the first frame,
/// between frames, past the end) is [`VideoError::NoFrameAt`] naming the nearest timestamps seen.
pub fn read_rgb_frames_at(path: &Path, times_s: &[f64], tolerance_s: f64) -> Result<Vec<RgbImage>, VideoError> {
    init();
    let invalid = |reason: String| VideoError::InvalidInput { path: path.to_path_buf(), reason };
    if times_s.iter().any(|t| !t.is_finite()) || times_s.windows(2).any(|w| w[1] < w[0]) {
        return Err(invalid(format!("times must be finite and ascending: {times_s:?}")));
    }
    let Some(&first) = times_s.first() else { return Ok(Vec::new()) };
    let mut input = open(path)?;
    let stream = input.streams().best(media::Type::Video).ok_or_else(|| no_stream(path))?;
    let (stream_index, time_base) = (stream.index(), f64::from(stream.time_base()));
    let mut decoder = codec::context::Context::from_parameters(stream.parameters())
        .and_then(|c| c.decoder().video())
        .map_err(|source| VideoError::Open { path: path.to_path_buf(), source })?;
    // avformat_seek_file with stream -1 takes AV_TIME_BASE units; max = ts lands on a keyframe at or before.
    let ts = ((first - tolerance_s).max(0.0) * f64::from(ffmpeg_next::ffi::AV_TIME_BASE)) as i64;
    if ts > 0 {
        input.seek(ts, ..ts).map_err(|source| VideoError::Decode { path: path.to_path_buf(), frame: 0, source })?;
    }
    let mut out = Vec::with_capacity(times_s.len());
    let mut scaler: Option<(scaling::Context, Pixel, u32, u32)> = None;
    let mut decoded = frame::Video::empty();
    let mut last_seen: Option<f64> = None;
    let mut decoded_count = 0usize;
    let miss = |time: f64, seen: Option<f64>, next: Option<f64>| VideoError::NoFrameAt {
        path: path.to_path_buf(),
        time,
        before: seen,
        after: next,
    };
    // Takes every ready frame; `true` once every time has its frame.
    let mut drain = |decoder: &mut ffmpeg_next::decoder::Video,
                     out: &mut Vec<RgbImage>,
                     last_seen: &mut Option<f64>|
     -> Result<bool, VideoError> {
        loop {
            match decoder.receive_frame(&mut decoded) {
                Ok(()) => {
                    decoded_count += 1;
                    let Some(pts) = decoded.timestamp().or(decoded.pts()) else { continue };
                    let t = pts as f64 * time_base;
                    while let Some(&want) = times_s.get(out.len()) {
                        if (t - want).abs() <= tolerance_s {
                            out.push(to_rgb(path, &decoded, &mut scaler)?);
                        } else if t > want {
                            return Err(miss(want, *last_seen, Some(t)));
                        } else {
                            break;
                        }
                    }
                    *last_seen = Some(t);
                    if out.len() == times_s.len() {
                        return Ok(true);
                    }
                }
                Err(FfError::Other { errno }) if errno == EAGAIN => return Ok(false),
                Err(FfError::Eof) => return Ok(false),
                Err(source) => {
                    return Err(VideoError::Decode { path: path.to_path_buf(), frame: decoded_count, source });
                }
            }
        }
    };
    for (stream, packet) in input.packets() {
        if stream.index() != stream_index {
            continue;
        }
        decoder.send_packet(&packet).map_err(|source| VideoError::Decode {
            path: path.to_path_buf(),
            frame: out.len(),
            source,
        })?;
        if drain(&mut decoder, &mut out, &mut last_seen)? {
            return Ok(out);
        }
    }
    decoder.send_eof().map_err(|source| VideoError::Decode { path: path.to_path_buf(), frame: out.len(), source })?;
    if drain(&mut decoder, &mut out, &mut last_seen)? {
        return Ok(out);
    }
    if last_seen.is_none() {
        return Err(VideoError::Empty { path: path.to_path_buf() });
    }
    Err(miss(times_s[out.len()], last_seen, None))
}

/// One frame by presentation time; see [`read_rgb_frames_at`].
pub fn read_rgb_frame_at(path: &Path, time_s: f64, tolerance_s: f64) -> Result<RgbImage, VideoError> {
    Ok(read_rgb_frames_at(path, &[time_s], tolerance_s)?.remove(0))
}
