//! Writing RAM-layout pickles (fixtures) and making entries the way RAM made them.

use std::path::Path;

use image::{GrayImage, RgbImage};

use super::{CROP_MARGIN_PX, RamEntry};
use crate::FormatError;
use crate::pickle::{NdArray, NumpyModule, Value, pickle_protocol4};

fn array_from_rgb(img: &RgbImage) -> Value {
    let dtype = crate::pickle::Dtype { kind: 'u', itemsize: 1, byteorder: '|' };
    let shape = vec![img.height() as usize, img.width() as usize, 3];
    Value::Array(std::sync::Arc::new(NdArray { dtype, shape, fortran_order: false, data: img.as_raw().clone() }))
}

fn traj_value(traj: &[[f64; 2]]) -> Value {
    Value::List(traj.iter().map(|p| Value::Tuple(vec![Value::Float(p[0]), Value::Float(p[1])])).collect())
}

/// The dict of one demonstration, as RAM released them.
pub fn entry_to_value(e: &RamEntry) -> Value {
    Value::Dict(vec![
        (Value::Str("img".into()), array_from_rgb(&e.img)),
        (Value::Str("traj".into()), traj_value(&e.traj)),
        (Value::Str("masked_img".into()), array_from_rgb(&e.masked_img)),
        (Value::Str("mask".into()), array_from_rgb(&e.mask)),
        (Value::Str("name".into()), Value::Str(e.name.clone())),
    ])
}

/// A dict of parallel lists, one item per demonstration (the layout no released file is known to use).
pub fn entries_to_value(entries: &[RamEntry]) -> Value {
    let list = |f: &dyn Fn(&RamEntry) -> Value| Value::List(entries.iter().map(f).collect());
    Value::Dict(vec![
        (Value::Str("img".into()), list(&|e| array_from_rgb(&e.img))),
        (Value::Str("traj".into()), list(&|e| traj_value(&e.traj))),
        (Value::Str("masked_img".into()), list(&|e| array_from_rgb(&e.masked_img))),
        (Value::Str("mask".into()), list(&|e| array_from_rgb(&e.mask))),
        (Value::Str("name".into()), list(&|e| Value::Str(e.name.clone()))),
    ])
}

fn write_value(path: &Path, value: &Value, numpy: NumpyModule) -> Result<(), FormatError> {
    let bytes = pickle_protocol4(value, numpy, true);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| FormatError::io(dir, e))?;
    }
    raap_schemas::write_atomic(path, |f| std::io::Write::write_all(f, &bytes)).map_err(|e| FormatError::io(path, e))
}

/// Writes one demonstration as RAM released it (protocol 4, traj points as numpy float64 scalars),
/// atomically.
pub fn write_ram_pkl(path: &Path, entry: &RamEntry, numpy: NumpyModule) -> Result<(), FormatError> {
    write_value(path, &entry_to_value(entry), numpy)
}

/// Writes a dict of parallel lists (protocol 4), atomically.
pub fn write_ram_pkl_lists(path: &Path, entries: &[RamEntry], numpy: NumpyModule) -> Result<(), FormatError> {
    write_value(path, &entries_to_value(entries), numpy)
}

/// An entry made the way RAM made them: crop = the mask's box ± [`CROP_MARGIN_PX`] clipped to the frame,
/// `masked_img` = object pixels else white, `mask` = 255 on the object ×3; `traj_frame` in frame pixels.
/// Returns the entry and its crop box `[x0, y0, x1, y1)`.
pub fn make_entry(
    img: RgbImage,
    object: &GrayImage,
    traj_frame: &[[f64; 2]],
    name: &str,
) -> Option<(RamEntry, [u32; 4])> {
    let on: Vec<(u32, u32)> =
        object.enumerate_pixels().filter(|(_, _, p)| p.0[0] > 127).map(|(x, y, _)| (x, y)).collect();
    let (x0, y0) = on.iter().fold((u32::MAX, u32::MAX), |(a, b), &(x, y)| (a.min(x), b.min(y)));
    let (x1, y1) = on.iter().fold((0, 0), |(a, b), &(x, y)| (a.max(x + 1), b.max(y + 1)));
    if on.is_empty() {
        return None;
    }
    let crop = [
        x0.saturating_sub(CROP_MARGIN_PX),
        y0.saturating_sub(CROP_MARGIN_PX),
        (x1 + CROP_MARGIN_PX).min(img.width()),
        (y1 + CROP_MARGIN_PX).min(img.height()),
    ];
    let (w, h) = (crop[2] - crop[0], crop[3] - crop[1]);
    let mut masked_img = RgbImage::from_pixel(w, h, image::Rgb([255, 255, 255]));
    let mut mask = RgbImage::new(w, h);
    for (x, y) in on {
        masked_img.put_pixel(x - crop[0], y - crop[1], *img.get_pixel(x, y));
        mask.put_pixel(x - crop[0], y - crop[1], image::Rgb([255, 255, 255]));
    }
    let traj = traj_frame.iter().map(|p| [p[0] - crop[0] as f64, p[1] - crop[1] as f64]).collect();
    Some((RamEntry { img, traj, masked_img, mask, name: name.to_string() }, crop))
}
