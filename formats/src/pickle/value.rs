//! What the safe unpickler produces: plain data, numpy arrays as raw bytes + dtype + shape.

use std::sync::Arc;

/// A numpy dtype as pickled (`numpy.dtype("f8", False, True)` + BUILD state with the byte order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Dtype {
    /// numpy's kind code: `u` unsigned, `i` signed, `f` float, `b` bool, …
    pub kind: char,
    /// Bytes per element.
    pub itemsize: usize,
    /// `<` little, `>` big, `|` not applicable (1-byte types), `=` native.
    pub byteorder: char,
}

impl Dtype {
    /// Parses numpy's short codes (`u1`, `f8`, `i4`, `b1`, …).
    pub fn parse(spec: &str) -> Option<Self> {
        let (order, rest) = match spec.chars().next()? {
            c @ ('<' | '>' | '|' | '=') => (c, &spec[1..]),
            _ => ('=', spec),
        };
        let kind = rest.chars().next()?;
        let itemsize: usize = rest[1..].parse().ok()?;
        if !matches!(kind, 'u' | 'i' | 'f' | 'b')
            || !matches!(itemsize, 1 | 2 | 4 | 8)
            || (kind == 'f' && itemsize == 1)
        {
            return None;
        }
        let byteorder = if itemsize == 1 { '|' } else { order };
        Some(Self { kind, itemsize, byteorder })
    }

    pub fn is_little_endian(&self) -> bool {
        match self.byteorder {
            '>' => false,
            '<' | '|' => true,
            _ => cfg!(target_endian = "little"),
        }
    }

    /// numpy's short code without byte order (`f8`).
    pub fn code(&self) -> String {
        format!("{}{}", self.kind, self.itemsize)
    }

    /// Decodes one element to f64.
    pub fn element_f64(&self, bytes: &[u8]) -> f64 {
        let mut b = [0u8; 8];
        b[..self.itemsize].copy_from_slice(&bytes[..self.itemsize]);
        if !self.is_little_endian() {
            b[..self.itemsize].reverse();
        }
        let u = u64::from_le_bytes(b);
        let shift = 64 - 8 * self.itemsize as u32;
        match (self.kind, self.itemsize) {
            ('f', 4) => f32::from_bits(u as u32) as f64,
            ('f', 8) => f64::from_bits(u),
            ('f', 2) => half_to_f64(u as u16),
            ('i', _) => (((u << shift) as i64) >> shift) as f64,
            _ => u as f64,
        }
    }
}

fn half_to_f64(h: u16) -> f64 {
    let sign = if h >> 15 == 1 { -1.0 } else { 1.0 };
    let exp = ((h >> 10) & 0x1f) as i32;
    let frac = (h & 0x3ff) as f64;
    sign * match exp {
        0 => frac * 2f64.powi(-24),
        31 if frac == 0.0 => f64::INFINITY,
        31 => f64::NAN,
        e => (1.0 + frac / 1024.0) * 2f64.powi(e - 15),
    }
}

/// A numpy array's raw buffer, as pickled.
#[derive(Debug, Clone, PartialEq)]
pub struct NdArray {
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    pub fortran_order: bool,
    pub data: Vec<u8>,
}

impl NdArray {
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The buffer in C (row-major) order.
    pub fn c_order_data(&self) -> Vec<u8> {
        if !self.fortran_order || self.shape.len() < 2 {
            return self.data.clone();
        }
        let n = self.len();
        let size = self.dtype.itemsize;
        let mut out = vec![0u8; self.data.len()];
        let mut index = vec![0usize; self.shape.len()];
        for c_pos in 0..n {
            // Fortran position of the same multi-index: first axis fastest.
            let mut f_pos = 0;
            for axis in (0..self.shape.len()).rev() {
                f_pos = f_pos * self.shape[axis] + index[axis];
            }
            out[c_pos * size..(c_pos + 1) * size].copy_from_slice(&self.data[f_pos * size..(f_pos + 1) * size]);
            for axis in (0..self.shape.len()).rev() {
                index[axis] += 1;
                if index[axis] < self.shape[axis] {
                    break;
                }
                index[axis] = 0;
            }
        }
        out
    }

    /// Every element as f64, C order.
    pub fn to_f64(&self) -> Vec<f64> {
        self.c_order_data().chunks_exact(self.dtype.itemsize).map(|e| self.dtype.element_f64(e)).collect()
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Bytes(Vec<u8>),
    List(Vec<Value>),
    Tuple(Vec<Value>),
    /// Insertion order kept.
    Dict(Vec<(Value, Value)>),
    Array(Arc<NdArray>),
    Dtype(Dtype),
}

impl Value {
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::None => "None",
            Value::Bool(_) => "bool",
            Value::Int(_) => "int",
            Value::Float(_) => "float",
            Value::Str(_) => "str",
            Value::Bytes(_) => "bytes",
            Value::List(_) => "list",
            Value::Tuple(_) => "tuple",
            Value::Dict(_) => "dict",
            Value::Array(_) => "numpy.ndarray",
            Value::Dtype(_) => "numpy.dtype",
        }
    }

    /// The value under a string key of a dict.
    pub fn get(&self, key: &str) -> Option<&Value> {
        match self {
            Value::Dict(items) => items.iter().find(|(k, _)| matches!(k, Value::Str(s) if s == key)).map(|(_, v)| v),
            _ => None,
        }
    }

    /// Items of a list or tuple.
    pub fn as_seq(&self) -> Option<&[Value]> {
        match self {
            Value::List(v) | Value::Tuple(v) => Some(v),
            _ => None,
        }
    }

    /// A number (Python or numpy scalar, or a 0-d / 1-element array).
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            Value::Bool(b) => Some(f64::from(u8::from(*b))),
            Value::Array(a) if a.len() == 1 => a.to_f64().first().copied(),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dtype_codes_and_elements() {
        let f8 = Dtype::parse("<f8").unwrap();
        assert_eq!(f8.element_f64(&1.5f64.to_le_bytes()), 1.5);
        let be = Dtype { byteorder: '>', ..f8.clone() };
        assert_eq!(be.element_f64(&1.5f64.to_be_bytes()), 1.5);
        assert_eq!(Dtype::parse("i2").unwrap().element_f64(&(-3i16).to_le_bytes()), -3.0);
        assert_eq!(Dtype::parse("u1").unwrap().byteorder, '|');
        assert!(Dtype::parse("O8").is_none() && Dtype::parse("U5").is_none());
    }

    #[test]
    fn fortran_order_is_reordered() {
        // [[1, 2, 3], [4, 5, 6]] stored column-major: 1 4 2 5 3 6.
        let a = NdArray {
            dtype: Dtype::parse("u1").unwrap(),
            shape: vec![2, 3],
            fortran_order: true,
            data: vec![1, 4, 2, 5, 3, 6],
        };
        assert_eq!(a.c_order_data(), vec![1, 2, 3, 4, 5, 6]);
    }
}
