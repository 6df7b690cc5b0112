//! Hand pose pickles: `Hand_pose/handpose_{left,right}_hand/<sequence id>/<frame>.pickle`, a dict with
//! `poseCoeff` (48), `beta` (10), `trans` (3) and `kps2D` (21×2: the MANO joints projected into the frame,
//! pixels, x then y). Read with the crate's safe unpickler (nothing is executed); only `kps2D` is used.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::layout::{HAND_POSE_DIR, SequenceId};
use crate::EpisodeError;
use crate::pickle::{Dtype, NdArray, NumpyModule, Value, pickle_protocol4, unpickle};

/// Which hand's folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hand {
    Left,
    Right,
}

impl Hand {
    fn folder(self) -> &'static str {
        match self {
            Hand::Left => "handpose_left_hand",
            Hand::Right => "handpose_right_hand",
        }
    }
}

/// The pickle of `frame` (named `<frame>.pickle` or `<frame:05d>.pickle`), if present.
pub fn handpose_path(hand_pose_root: &Path, hand: Hand, seq: &SequenceId, frame: usize) -> Option<PathBuf> {
    let dir = hand_pose_root.join(hand.folder()).join(seq.to_string());
    [format!("{frame}.pickle"), format!("{frame:05}.pickle")].into_iter().map(|n| dir.join(n)).find(|p| p.is_file())
}

/// The 21 projected keypoints (frame px) of one pickle.
pub fn read_kps2d(path: &Path) -> Result<Vec<[f64; 2]>, EpisodeError> {
    let p = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| EpisodeError::new(&p, "kps2D", e.to_string()))?;
    let value = unpickle(&bytes).map_err(|e| EpisodeError::new(&p, "pickle", e.to_string()))?;
    let kps = value.get("kps2D").ok_or_else(|| EpisodeError::new(&p, "kps2D", "missing from the pickled dict"))?;
    let flat: Vec<f64> = match kps {
        Value::Array(a) if a.shape.len() == 2 && a.shape[1] == 2 => a.to_f64(),
        Value::Array(a) => {
            return Err(EpisodeError::new(&p, "kps2D", format!("shape {:?}, expected (21, 2)", a.shape)));
        }
        other => match other.as_seq() {
            // A list of (x, y) pairs.
            Some(items) => items
                .iter()
                .flat_map(|it| match it.as_seq() {
                    Some([x, y]) => vec![x.as_f64(), y.as_f64()],
                    _ => vec![None],
                })
                .collect::<Option<Vec<f64>>>()
                .ok_or_else(|| EpisodeError::new(&p, "kps2D", "not a list of (x, y) pairs"))?,
            None => return Err(EpisodeError::new(&p, "kps2D", format!("a {}, expected an array", other.type_name()))),
        },
    };
    let points: Vec<[f64; 2]> = flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    if points.is_empty() || points.iter().any(|q| !q[0].is_finite() || !q[1].is_finite()) {
        return Err(EpisodeError::new(&p, "kps2D", "empty or not finite"));
    }
    Ok(points)
}

/// The mean of a frame's keypoints for the first hand that has a pickle (right, then left).
pub fn hand_centre(root: &Path, seq: &SequenceId, frame: usize) -> Result<Option<[f64; 2]>, EpisodeError> {
    for hand in [Hand::Right, Hand::Left] {
        if let Some(path) = handpose_path(root, hand, seq, frame) {
            let k = read_kps2d(&path)?;
            let n = k.len() as f64;
            return Ok(Some([k.iter().map(|q| q[0]).sum::<f64>() / n, k.iter().map(|q| q[1]).sum::<f64>() / n]));
        }
    }
    Ok(None)
}

/// Writes a pickle with the release's keys (`poseCoeff`, `beta`, `trans` zero; `kps2D` as given).
pub fn write_handpose(
    dataset_root: &Path,
    hand: Hand,
    seq: &SequenceId,
    frame: usize,
    kps2d: &[[f64; 2]],
) -> std::io::Result<()> {
    let array = |shape: Vec<usize>, values: &[f64]| {
        Value::Array(Arc::new(NdArray {
            dtype: Dtype::parse("<f8").expect("valid dtype"),
            shape,
            fortran_order: false,
            data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        }))
    };
    let flat: Vec<f64> = kps2d.iter().flatten().copied().collect();
    let dict = Value::Dict(vec![
        (Value::Str("poseCoeff".into()), array(vec![48], &[0.0; 48])),
        (Value::Str("beta".into()), array(vec![10], &[0.0; 10])),
        (Value::Str("trans".into()), array(vec![3], &[0.0; 3])),
        (Value::Str("kps2D".into()), array(vec![kps2d.len(), 2], &flat)),
    ]);
    let dir = dataset_root.join(HAND_POSE_DIR).join(hand.folder()).join(seq.to_string());
    std::fs::create_dir_all(&dir)?;
    let bytes = pickle_protocol4(&dict, NumpyModule::Core, false);
    raap_schemas::write_atomic(&dir.join(format!("{frame}.pickle")), |f| f.write_all(&bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kps_round_trip_and_centre() {
        let dir = tempfile::tempdir().unwrap();
        let seq = SequenceId::new(1, 1, 5, 10, 100, 2, 1);
        let kps: Vec<[f64; 2]> = (0..21).map(|i| [10.0 + i as f64, 20.0 - i as f64]).collect();
        write_handpose(dir.path(), Hand::Right, &seq, 4, &kps).unwrap();
        let root = dir.path().join(HAND_POSE_DIR);
        let path = handpose_path(&root, Hand::Right, &seq, 4).unwrap();
        assert_eq!(read_kps2d(&path).unwrap(), kps);
        assert_eq!(hand_centre(&root, &seq, 4).unwrap(), Some([20.0, 10.0]));
        assert_eq!(hand_centre(&root, &seq, 5).unwrap(), None);
        std::fs::write(&path, b"\x80\x04junk").unwrap();
        assert_eq!(read_kps2d(&path).unwrap_err().field, "pickle");
    }
}
