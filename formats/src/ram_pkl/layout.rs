//! The two dict layouts a RAM pickle can have, decoded into [`RamEntry`]s.
//!
//! - **One demonstration** (what RAM released): `img`, `masked_img`, `mask` are single uint8 H×W×3 arrays,
//!   `traj` a list of (x, y) tuples (numpy float64 scalars), `name` a str.
//! - **Parallel lists** (one item per demonstration under each key): no released file is known to use it;
//!   it is still read because raap's own fixture writer wrote it before 2026-12-21 and an earlier design note
//!   described the release so.

use super::{KEYS, RamEntry};
use crate::EpisodeError;
use crate::pickle::{NdArray, Value};
use image::RgbImage;

/// What each key of the one-demonstration dict must hold (for error messages).
const EXPECTED: &str = "one demonstration {img: numpy.ndarray uint8 H×W×3, traj: list of (x, y), \
     masked_img: numpy.ndarray uint8 h×w×3, mask: numpy.ndarray uint8 h×w×3, name: str}, \
     or parallel lists of those";

fn rgb_from_array(a: &NdArray) -> Result<RgbImage, String> {
    if a.dtype.code() != "u1" {
        return Err(format!("expected uint8, found {}", a.dtype.code()));
    }
    let (h, w, gray) = match a.shape.as_slice() {
        [h, w, 3] => (*h, *w, false),
        [h, w] | [h, w, 1] => (*h, *w, true),
        other => return Err(format!("expected H×W×3 (or H×W), found shape {other:?}")),
    };
    let data = a.c_order_data();
    let data = if gray { data.iter().flat_map(|&v| [v, v, v]).collect() } else { data };
    RgbImage::from_raw(w as u32, h as u32, data).ok_or_else(|| "buffer size does not match the shape".into())
}

fn image(v: &Value) -> Result<RgbImage, String> {
    match v {
        Value::Array(a) => rgb_from_array(a),
        other => Err(format!("expected a numpy array, found {}", other.type_name())),
    }
}

fn traj(v: &Value) -> Result<Vec<[f64; 2]>, String> {
    let points = v.as_seq().ok_or_else(|| format!("expected a list of points, found {}", v.type_name()))?;
    points
        .iter()
        .enumerate()
        .map(|(j, p)| {
            let xy: Vec<f64> = match p {
                Value::Array(a) => a.to_f64(),
                other => other.as_seq().unwrap_or(&[]).iter().filter_map(Value::as_f64).collect(),
            };
            match xy.as_slice() {
                [x, y] if x.is_finite() && y.is_finite() => Ok([*x, *y]),
                _ => Err(format!("point {j} is not two finite numbers: {p:?}")),
            }
        })
        .collect()
}

/// One demonstration from its five values, in [`KEYS`] order; `at` names it in errors.
fn entry(values: [&Value; 5], at: &str) -> Result<RamEntry, EpisodeError> {
    let fail = |key: &str, reason: String| EpisodeError::new(at, key, reason);
    let name = match values[4] {
        Value::Str(s) => s.clone(),
        other => return Err(fail("name", format!("expected str, found {}", other.type_name()))),
    };
    Ok(RamEntry {
        img: image(values[0]).map_err(|e| fail("img", e))?,
        traj: traj(values[1]).map_err(|e| fail("traj", e))?,
        masked_img: image(values[2]).map_err(|e| fail("masked_img", e))?,
        mask: image(values[3]).map_err(|e| fail("mask", e))?,
        name,
    })
}

/// `key: type` for every key of a dict, for the error of a dict that fits neither layout.
fn keys_found(items: &[(Value, Value)]) -> String {
    let keys: Vec<String> = items
        .iter()
        .map(|(k, v)| match k {
            Value::Str(s) => format!("{s}: {}", v.type_name()),
            other => format!("<{}>: {}", other.type_name(), v.type_name()),
        })
        .collect();
    if keys.is_empty() { "no keys".into() } else { keys.join(", ") }
}

/// How the file is laid out, decided by the type of its `img`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    OneDemonstration,
    ParallelLists,
}

/// Decodes the top-level dict. A file that fits neither layout is an `Err` naming the keys found and the
/// types expected; in the lists layout a bad item is that item's error and the others go on.
pub fn entries_from_value(
    v: &Value,
    path: &str,
) -> Result<(Layout, Vec<Result<RamEntry, EpisodeError>>), EpisodeError> {
    let Value::Dict(items) = v else {
        return Err(EpisodeError::new(
            path,
            "layout",
            format!("expected a dict at the top level, found {}", v.type_name()),
        ));
    };
    let neither = || {
        EpisodeError::new(
            path,
            "layout",
            format!("fits no RAM layout: found {}; expected {EXPECTED}", keys_found(items)),
        )
    };
    let values: Vec<&Value> = KEYS.iter().filter_map(|k| v.get(k)).collect();
    let Ok(values) = <[&Value; 5]>::try_from(values) else { return Err(neither()) };
    match values[0] {
        Value::Array(_) => Ok((Layout::OneDemonstration, vec![entry(values, path)])),
        Value::List(_) | Value::Tuple(_) => {
            let lists: Vec<&[Value]> = values.iter().map(|v| v.as_seq()).collect::<Option<_>>().ok_or_else(neither)?;
            let n = lists[0].len();
            if let Some((key, l)) = KEYS.iter().zip(&lists).find(|(_, l)| l.len() != n) {
                return Err(EpisodeError::new(path, *key, format!("has {} items, `img` has {n}", l.len())));
            }
            let entries = (0..n).map(|i| entry(std::array::from_fn(|k| &lists[k][i]), &format!("{path}#{i}")));
            Ok((Layout::ParallelLists, entries.collect()))
        }
        _ => Err(neither()),
    }
}
