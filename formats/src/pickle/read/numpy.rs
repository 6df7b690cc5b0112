//! The numpy side of the unpickler: the table of allowed globals and what REDUCE and BUILD do with them,
//! re-implemented as data transforms (nothing is imported or called).

use std::sync::Arc;

use super::{Machine, Obj, PickleError};
use crate::pickle::value::{Dtype, NdArray};

/// The only callables a pickle may name: numpy's reconstruction helpers (both `numpy.core` of numpy 1.x
/// and `numpy._core` of numpy 2), and `_codecs.encode`, which protocol 2 uses to spell bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Global {
    Reconstruct,
    NdArrayType,
    DtypeType,
    Scalar,
    FromBuffer,
    CodecsEncode,
}

pub(super) fn allowed_global(module: &str, name: &str) -> Option<Global> {
    let core = matches!(module, "numpy.core.multiarray" | "numpy._core.multiarray");
    match (module, name) {
        (_, "_reconstruct") if core => Some(Global::Reconstruct),
        (_, "scalar") if core => Some(Global::Scalar),
        ("numpy", "ndarray") => Some(Global::NdArrayType),
        ("numpy", "dtype") => Some(Global::DtypeType),
        ("numpy.core.numeric" | "numpy._core.numeric", "_frombuffer") => Some(Global::FromBuffer),
        ("_codecs", "encode") => Some(Global::CodecsEncode),
        _ => None,
    }
}

impl Machine<'_> {
    pub(super) fn global(&mut self, module: &str, name: &str) -> Result<(), PickleError> {
        let g = allowed_global(module, name).ok_or_else(|| PickleError::Global {
            offset: self.at,
            module: module.to_string(),
            name: name.to_string(),
        })?;
        self.push(Obj::Global(g));
        Ok(())
    }

    pub(super) fn array(
        &self,
        dtype: Dtype,
        shape: Vec<usize>,
        fortran_order: bool,
        data: &[u8],
    ) -> Result<Obj, PickleError> {
        let want = shape.iter().try_fold(dtype.itemsize, |acc, &d| acc.checked_mul(d));
        if want != Some(data.len()) {
            return Err(self.invalid(format!(
                "array {shape:?} of {} needs {want:?} bytes, has {}",
                dtype.code(),
                data.len()
            )));
        }
        Ok(Obj::Array(Arc::new(NdArray { dtype, shape, fortran_order, data: data.to_vec() })))
    }

    pub(super) fn reduce(&mut self) -> Result<(), PickleError> {
        let args = self.pop()?;
        let func = self.pop()?;
        let Obj::Global(g) = self.arena[func] else { return Err(self.invalid("REDUCE of a non-callable")) };
        let args = self.tuple(args)?;
        let obj = match (g, args.as_slice()) {
            (Global::Reconstruct, [cls, _shape, _code]) => match self.arena[*cls] {
                Obj::Global(Global::NdArrayType) => Obj::PendingArray,
                _ => return Err(self.invalid("_reconstruct of a class other than numpy.ndarray")),
            },
            (Global::DtypeType, [spec, ..]) => {
                let spec = self.text(*spec)?;
                Obj::Dtype(
                    Dtype::parse(spec).ok_or_else(|| self.invalid(format!("dtype `{spec}` refused (numeric only)")))?,
                )
            }
            (Global::Scalar, [dtype, data]) => {
                let dtype = self.dtype(*dtype)?;
                let data = self.bytes(*data)?;
                if data.len() != dtype.itemsize {
                    return Err(self.invalid(format!("scalar of {} with {} bytes", dtype.code(), data.len())));
                }
                let v = dtype.element_f64(&data);
                match dtype.kind {
                    'f' => Obj::Float(v),
                    'b' => Obj::Bool(v != 0.0),
                    'u' if dtype.itemsize == 8 => {
                        Obj::Int(i64::try_from(v as u64).map_err(|_| self.invalid("u8 overflow"))?)
                    }
                    _ => Obj::Int(v as i64),
                }
            }
            (Global::FromBuffer, [buf, dtype, shape, order]) => {
                let (buf, dtype, shape) = (self.bytes(*buf)?, self.dtype(*dtype)?, self.shape(*shape)?);
                let fortran = self.text(*order)? == "F";
                self.array(dtype, shape, fortran, &buf)?
            }
            (Global::CodecsEncode, [text, encoding]) if self.text(*encoding)? == "latin1" => {
                let s = self.text(*text)?;
                let bytes: Option<Vec<u8>> = s.chars().map(|c| u8::try_from(u32::from(c)).ok()).collect();
                Obj::Bytes(Arc::new(bytes.ok_or_else(|| self.invalid("latin1 text has a char > 255"))?))
            }
            (g, a) => return Err(self.invalid(format!("{g:?} called with {} arguments", a.len()))),
        };
        self.push(obj);
        Ok(())
    }

    pub(super) fn build(&mut self) -> Result<(), PickleError> {
        let state = self.pop()?;
        let target = self.top()?;
        match self.arena[target].clone() {
            Obj::PendingArray => {
                let s = self.tuple(state)?;
                let [_version, shape, dtype, fortran, raw] = s.as_slice() else {
                    return Err(self.invalid(format!("ndarray state needs 5 items, has {}", s.len())));
                };
                let (shape, dtype, fortran) = (self.shape(*shape)?, self.dtype(*dtype)?, self.int(*fortran)? != 0);
                let raw = self.bytes(*raw)?;
                self.arena[target] = self.array(dtype, shape, fortran, &raw)?;
            }
            Obj::Dtype(mut d) => {
                let s = self.tuple(state)?;
                let order = s.get(1).ok_or_else(|| self.invalid("dtype state without byte order"))?;
                let order = self.text(*order)?.chars().next().unwrap_or('|');
                if !matches!(order, '<' | '>' | '|' | '=') {
                    return Err(self.invalid(format!("dtype byte order `{order}`")));
                }
                if d.itemsize > 1 {
                    d.byteorder = order;
                }
                self.arena[target] = Obj::Dtype(d);
            }
            _ => return Err(self.invalid("BUILD on an object that is not a numpy array or dtype")),
        }
        Ok(())
    }
}
