//! NumPy `.npy` arrays of floats, through the `npyz` crate (header versions 1–3, either byte order, C or
//! Fortran order on read; writes are C order, little-endian, header v1, as `numpy.save` writes them).
//! HOI4D keeps camera intrinsics as `camera_params/ZY2021080000X/intrin.npy`, a 3×3 float array.

use std::io::{self, Write};
use std::path::{Path, PathBuf};

use npyz::{NpyFile, Order, WriterBuilder};
use raap_schemas::write_atomic;

#[derive(Debug, thiserror::Error)]
pub enum NpyError {
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: io::Error },
    #[error("{}: not a valid .npy file: {source}", path.display())]
    Format { path: PathBuf, source: io::Error },
    #[error("{}: dtype {dtype} where a float (f4 or f8) array was expected", path.display())]
    DType { path: PathBuf, dtype: String },
    #[error("{}: shape {found:?} where {expected:?} was expected", path.display())]
    Shape { path: PathBuf, found: Vec<usize>, expected: Vec<usize> },
    #[error("{}: {reason}", path.display())]
    Invalid { path: PathBuf, reason: String },
}

/// A float array in C (row-major) order.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

/// Reads a float32 or float64 array (widened to f64), in C order whatever the file's order.
pub fn read_npy_f64(path: &Path) -> Result<NpyArray, NpyError> {
    let bytes = std::fs::read(path).map_err(|source| NpyError::Io { path: path.to_path_buf(), source })?;
    let format = |source| NpyError::Format { path: path.to_path_buf(), source };
    check_header_len(&bytes).map_err(|reason| NpyError::Invalid { path: path.to_path_buf(), reason })?;
    // npyz multiplies the header's shape unchecked (a debug build panics on overflow; the fuzzers found it):
    // a panic while parsing is this file's error.
    let file = std::panic::catch_unwind(|| NpyFile::new(&bytes[..]))
        .map_err(|_| NpyError::Invalid { path: path.to_path_buf(), reason: "header shape overflows".into() })?
        .map_err(format)?;
    let shape: Vec<usize> = file.shape().iter().map(|&d| d as usize).collect();
    // The shape comes from the file: checked against the file's size before anything is reserved for it
    // (a float is at least 4 bytes), so a damaged header is an error, not a multi-gigabyte allocation.
    let values = shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
    if values.is_none_or(|n| n.saturating_mul(4) > bytes.len()) {
        return Err(NpyError::Invalid {
            path: path.to_path_buf(),
            reason: format!("shape {shape:?} needs more data than the file's {} bytes", bytes.len()),
        });
    }
    let order = file.order();
    let data: Vec<f64> = match file.try_data::<f64>() {
        Ok(reader) => reader.collect::<io::Result<_>>().map_err(format)?,
        Err(file) => match file.try_data::<f32>() {
            Ok(reader) => reader.map(|v| v.map(f64::from)).collect::<io::Result<_>>().map_err(format)?,
            Err(file) => {
                return Err(NpyError::DType { path: path.to_path_buf(), dtype: format!("{:?}", file.dtype()) });
            }
        },
    };
    if data.len() != shape.iter().product::<usize>() {
        return Err(NpyError::Invalid {
            path: path.to_path_buf(),
            reason: format!("{} values for shape {shape:?}", data.len()),
        });
    }
    let data = if order == Order::Fortran && shape.len() > 1 { fortran_to_c(&data, &shape) } else { data };
    Ok(NpyArray { shape, data })
}

/// The header length the file claims, checked against its size: npyz reserves that many bytes before it reads
/// them, so a damaged length field would be a gigabytes-long allocation.
fn check_header_len(bytes: &[u8]) -> Result<(), String> {
    let field = match bytes.get(6) {
        Some(1) => bytes.get(8..10).map(|b| usize::from(u16::from_le_bytes([b[0], b[1]]))),
        Some(2 | 3) => bytes.get(8..12).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize),
        // Not a version npyz reads: its own error names it.
        _ => return Ok(()),
    };
    match field {
        Some(len) if len <= bytes.len() => Ok(()),
        Some(len) => Err(format!("header length {len} is past the end of the {}-byte file", bytes.len())),
        None => Err(format!("truncated: {} bytes, no header length", bytes.len())),
    }
}

/// Writes a float64 array (C order, `<f8`), atomically.
pub fn write_npy_f64(path: &Path, shape: &[usize], data: &[f64]) -> Result<(), NpyError> {
    write_npy(path, shape, data)
}

/// Writes a float32 array (C order, `<f4`), atomically.
pub fn write_npy_f32(path: &Path, shape: &[usize], data: &[f32]) -> Result<(), NpyError> {
    write_npy(path, shape, data)
}

/// A 3×3 matrix such as a camera matrix `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]` (px).
pub fn read_matrix3(path: &Path) -> Result<[[f64; 3]; 3], NpyError> {
    let a = read_npy_f64(path)?;
    if a.shape != [3, 3] {
        return Err(NpyError::Shape { path: path.to_path_buf(), found: a.shape, expected: vec![3, 3] });
    }
    Ok(std::array::from_fn(|r| std::array::from_fn(|c| a.data[r * 3 + c])))
}

/// Writes a 3×3 float64 matrix.
pub fn write_matrix3(path: &Path, m: &[[f64; 3]; 3]) -> Result<(), NpyError> {
    write_npy_f64(path, &[3, 3], m.as_flattened())
}

fn write_npy<T: npyz::AutoSerialize + Copy>(path: &Path, shape: &[usize], data: &[T]) -> Result<(), NpyError> {
    if data.len() != shape.iter().product::<usize>() {
        return Err(NpyError::Invalid {
            path: path.to_path_buf(),
            reason: format!("{} values for shape {shape:?}", data.len()),
        });
    }
    let shape: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
    // Serialise in memory (arrays here are tiny), then replace the file atomically.
    let mut buf = Vec::new();
    {
        let mut w = npyz::WriteOptions::new()
            .default_dtype()
            .shape(&shape)
            .writer(&mut buf)
            .begin_nd()
            .map_err(|source| NpyError::Io { path: path.to_path_buf(), source })?;
        w.extend(data.iter().copied()).map_err(|source| NpyError::Io { path: path.to_path_buf(), source })?;
        w.finish().map_err(|source| NpyError::Io { path: path.to_path_buf(), source })?;
    }
    write_atomic(path, |f| f.write_all(&buf)).map_err(|source| NpyError::Io { path: path.to_path_buf(), source })
}

/// Reorders column-major values to row-major for any rank.
fn fortran_to_c(data: &[f64], shape: &[usize]) -> Vec<f64> {
    let n = data.len();
    let mut out = vec![0.0; n];
    let mut idx = vec![0usize; shape.len()];
    for (c_pos, slot) in out.iter_mut().enumerate() {
        // Multi-index of the C position, then its Fortran offset.
        let mut rem = c_pos;
        for (d, size) in shape.iter().enumerate().rev() {
            idx[d] = rem % size;
            rem /= size;
        }
        let mut f_pos = 0;
        for (d, size) in shape.iter().enumerate().rev() {
            f_pos = f_pos * size + idx[d];
        }
        *slot = data[f_pos];
    }
    out
}

#[cfg(test)]
mod tests;
