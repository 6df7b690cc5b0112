//! Hand–object contact and object motion from label maps (pure geometry; pixel `(x, y)` has coordinates
//! `(x, y)`, x right, y down).
//!
//! Contact: the hand (every label named "... Hand") touches an object label when at least
//! `min_contact_px` object pixels lie within `dilation_px` (Chebyshev) of a hand pixel. The contact point
//! is the mean of the centroids of the touching bands on both sides (object pixels near the hand, hand
//! pixels near the object), so it sits on the boundary between them.

use image::GrayImage;

/// Tolerances of the contact test, in mask pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactParams {
    pub dilation_px: u32,
    pub min_contact_px: usize,
}

impl Default for ContactParams {
    /// 3 px: annotators leave hairline gaps between hand and object; at HOI4D's 1920×1080 that is < 0.2%
    /// of the width.
    fn default() -> Self {
        ContactParams { dilation_px: 3, min_contact_px: 4 }
    }
}

/// A contact found in one label map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// The object label touched (the one with the most contact pixels).
    pub object_label: u8,
    /// Centroid of the touching band, mask pixels.
    pub point: [f64; 2],
    /// Object pixels within reach of the hand.
    pub pixels: usize,
}

/// The contact between any of `hands` and any of `objects` in `labels`, if there is one.
pub fn find_contact(labels: &GrayImage, hands: &[u8], objects: &[u8], p: &ContactParams) -> Option<Contact> {
    let (w, h) = (labels.width() as usize, labels.height() as usize);
    let raw = labels.as_raw();
    let hand: Vec<bool> = raw.iter().map(|l| hands.contains(l)).collect();
    if !hand.iter().any(|&b| b) {
        return None;
    }
    let near_hand = dilate(&hand, w, h, p.dilation_px as usize);
    let mut counts = [0usize; 256];
    for (l, &n) in raw.iter().zip(&near_hand) {
        if n && objects.contains(l) {
            counts[*l as usize] += 1;
        }
    }
    let (label, &pixels) = counts.iter().enumerate().max_by_key(|&(i, c)| (*c, std::cmp::Reverse(i)))?;
    if pixels < p.min_contact_px.max(1) {
        return None;
    }
    let label = label as u8;
    let object: Vec<bool> = raw.iter().map(|&l| l == label).collect();
    let near_object = dilate(&object, w, h, p.dilation_px as usize);
    let object_side = band_centroid(w, (0..w * h).filter(|&i| object[i] && near_hand[i]));
    let hand_side = band_centroid(w, (0..w * h).filter(|&i| hand[i] && near_object[i]));
    // The mean of the two sides' centroids, not of their union: a wide object would drag the union's
    // centroid onto its side of the boundary.
    let point = match (object_side, hand_side) {
        (Some(o), Some(h)) => [(o[0] + h[0]) / 2.0, (o[1] + h[1]) / 2.0],
        (Some(o), None) => o,
        _ => return None,
    };
    Some(Contact { object_label: label, point, pixels })
}

fn band_centroid(w: usize, pixels: impl Iterator<Item = usize>) -> Option<[f64; 2]> {
    let (mut sx, mut sy, mut n) = (0.0f64, 0.0f64, 0usize);
    for i in pixels {
        sx += (i % w) as f64;
        sy += (i / w) as f64;
        n += 1;
    }
    (n > 0).then(|| [sx / n as f64, sy / n as f64])
}

/// Centroid of the pixels labelled `label`, with their count; `None` if there are none.
pub fn centroid(labels: &GrayImage, label: u8) -> Option<([f64; 2], usize)> {
    let w = labels.width() as usize;
    let (mut sx, mut sy, mut n) = (0.0f64, 0.0f64, 0usize);
    for (i, &l) in labels.as_raw().iter().enumerate() {
        if l == label {
            sx += (i % w) as f64;
            sy += (i / w) as f64;
            n += 1;
        }
    }
    (n > 0).then(|| ([sx / n as f64, sy / n as f64], n))
}

/// Binary dilation by a (2r+1)² square: two passes of a running-window count, O(w·h) for any r.
pub fn dilate(mask: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    if r == 0 {
        return mask.to_vec();
    }
    let pass = |src: &[bool], len: usize, lines: usize, at: &dyn Fn(usize, usize) -> usize| -> Vec<bool> {
        let mut out = vec![false; src.len()];
        for line in 0..lines {
            // Count of set pixels in [i - r, i + r] along the line.
            let mut count = (0..len.min(r + 1)).filter(|&k| src[at(line, k)]).count();
            for i in 0..len {
                out[at(line, i)] = count > 0;
                if i + r + 1 < len && src[at(line, i + r + 1)] {
                    count += 1;
                }
                if i >= r && src[at(line, i - r)] {
                    count -= 1;
                }
            }
        }
        out
    };
    let rows = pass(mask, w, h, &|y, x| y * w + x);
    pass(&rows, h, w, &|x, y| y * w + x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    fn scene(w: u32, h: u32, hand_bottom: u32) -> GrayImage {
        // Object (1): x 20..40, y 20..30. Hand (2): x 27..33, rows up to `hand_bottom` (exclusive).
        GrayImage::from_fn(w, h, |x, y| {
            if (20..40).contains(&x) && (20..30).contains(&y) {
                Luma([1])
            } else if (27..33).contains(&x) && (10..hand_bottom).contains(&y) {
                Luma([2])
            } else {
                Luma([0])
            }
        })
    }

    #[test]
    fn dilation_matches_brute_force() {
        let (w, h) = (13, 9);
        let mask: Vec<bool> = (0..w * h).map(|i| (i * 7919) % 11 == 0).collect();
        for r in 0..4 {
            let fast = dilate(&mask, w, h, r);
            for y in 0..h {
                for x in 0..w {
                    let brute = (y.saturating_sub(r)..(y + r + 1).min(h))
                        .any(|yy| (x.saturating_sub(r)..(x + r + 1).min(w)).any(|xx| mask[yy * w + xx]));
                    assert_eq!(fast[y * w + x], brute, "r {r} at ({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn touching_hand_gives_boundary_point() {
        let p = ContactParams::default();
        let c = find_contact(&scene(64, 48, 20), &[2], &[1], &p).unwrap();
        assert_eq!(c.object_label, 1);
        // The boundary lies between rows 19 (hand) and 20 (object), centred on x = 29.5.
        assert!((c.point[0] - 29.5).abs() < 1e-9 && (c.point[1] - 19.5).abs() < 1e-9, "{c:?}");
        // A 6 px gap is out of reach; a 2 px gap is within it.
        assert_eq!(find_contact(&scene(64, 48, 14), &[2], &[1], &p), None);
        assert!(find_contact(&scene(64, 48, 18), &[2], &[1], &p).is_some());
        // No hand, or no allowed object: no contact.
        assert_eq!(find_contact(&scene(64, 48, 20), &[3], &[1], &p), None);
        assert_eq!(find_contact(&scene(64, 48, 20), &[2], &[4], &p), None);
    }

    #[test]
    fn centroid_of_a_box() {
        let (c, n) = centroid(&scene(64, 48, 20), 1).unwrap();
        assert_eq!(n, 200);
        assert_eq!(c, [29.5, 24.5]);
        assert_eq!(centroid(&scene(64, 48, 20), 9), None);
    }
}
