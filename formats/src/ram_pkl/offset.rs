//! Where RAM's crop sits in the frame (the offset is not stored), and the mask in frame pixels.

use image::{GrayImage, RgbImage};

use super::{CROP_MARGIN_PX, MAX_MEAN_ABS_DIFF, RamEntry};

/// Object pixels sampled per candidate offset; the early exit makes most offsets cost a few.
const SAMPLES: usize = 256;

fn is_object(p: &image::Rgb<u8>) -> bool {
    p.0 != [255, 255, 255]
}

/// Where `masked_img` sits in `img`: the `(x0, y0)` whose pixels match `masked_img`'s non-white (object)
/// pixels best, in frame pixels. RAM cut `masked_img` out of `img` (object pixels copied, the rest white),
/// so the object's pixels occur unchanged at the offset; ties (flat textures) go to the offset that agrees
/// with RAM's 100 px margin rule (crop = mask box ± 100 px, clipped to the image).
pub fn find_crop_offset(img: &RgbImage, masked_img: &RgbImage) -> Result<(u32, u32), String> {
    let (w, h) = masked_img.dimensions();
    let (fw, fh) = img.dimensions();
    if w > fw || h > fh || w == 0 || h == 0 {
        return Err(format!("masked_img {w}×{h} does not fit in img {fw}×{fh}"));
    }
    let object: Vec<(u32, u32, [u8; 3])> =
        masked_img.enumerate_pixels().filter(|(_, _, p)| is_object(p)).map(|(x, y, p)| (x, y, p.0)).collect();
    if object.is_empty() {
        return Err("masked_img has no object (all pixels are background white)".into());
    }
    let stride = (object.len() / SAMPLES).max(1);
    let samples: Vec<_> = object.iter().step_by(stride).copied().collect();
    // Offsets whose difference passes the acceptance limit can never be the answer: stop scoring them
    // there, so a wrong offset costs a few samples instead of all of them (a 1280×720 frame has ~10⁶).
    let limit = (MAX_MEAN_ABS_DIFF * (samples.len() * 3) as f64) as u64;
    let (bx0, by0) = object.iter().fold((u32::MAX, u32::MAX), |(a, b), &(x, y, _)| (a.min(x), b.min(y)));
    let (bx1, by1) = object.iter().fold((0, 0), |(a, b), &(x, y, _)| (a.max(x + 1), b.max(y + 1)));
    let margin_ok = |&(ox, oy): &(u32, u32)| {
        let axis = |o: u32, b0: u32, b1: u32, size: u32, full: u32| {
            let expect0 = (o + b0).saturating_sub(CROP_MARGIN_PX);
            let expect1 = (o + b1 + CROP_MARGIN_PX).min(full);
            expect0 == o && expect1 == o + size
        };
        axis(ox, bx0, bx1, w, fw) && axis(oy, by0, by1, h, fh)
    };
    let (mut best, mut ties) = (limit, Vec::new());
    for oy in 0..=fh - h {
        for ox in 0..=fw - w {
            let mut sad = 0u64;
            for &(x, y, p) in &samples {
                let q = img.get_pixel(ox + x, oy + y).0;
                sad += (0..3).map(|c| u64::from(p[c].abs_diff(q[c]))).sum::<u64>();
                if sad > best {
                    break;
                }
            }
            if sad < best {
                (best, ties) = (sad, vec![(ox, oy)]);
            } else if sad == best {
                ties.push((ox, oy));
            }
            // An exact match that the margin rule accepts is what the tie-break below would return: no later
            // offset can beat it (a flat frame, where every offset is exact, ends at once).
            if sad == 0 && margin_ok(&(ox, oy)) {
                return Ok((ox, oy));
            }
        }
    }
    if ties.is_empty() {
        return Err(format!(
            "masked_img does not occur in img (no offset within a mean abs difference of {MAX_MEAN_ABS_DIFF})"
        ));
    }
    Ok(ties.iter().find(|t| margin_ok(t)).copied().unwrap_or(ties[0]))
}

/// The mask in frame pixels (255 = object): RAM's `mask`, its polarity chosen to agree with `masked_img`.
pub(super) fn frame_mask(entry: &RamEntry, offset: (u32, u32)) -> GrayImage {
    let on = |p: &image::Rgb<u8>| p.0[0] > 127;
    let agree = entry.mask.pixels().zip(entry.masked_img.pixels()).filter(|(m, o)| on(m) == is_object(o)).count();
    let invert = agree * 2 < (entry.mask.width() * entry.mask.height()) as usize;
    let mut out = GrayImage::new(entry.img.width(), entry.img.height());
    for (x, y, p) in entry.mask.enumerate_pixels() {
        if on(p) != invert {
            out.put_pixel(offset.0 + x, offset.1 + y, image::Luma([255]));
        }
    }
    out
}
