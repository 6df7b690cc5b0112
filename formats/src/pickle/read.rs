//! The safe unpickler: a stack machine over an object arena that understands only the opcodes numpy
//! pickles of plain containers need, and calls only a fixed table of numpy constructors (re-implemented
//! here as data transforms: nothing is executed). Anything else is refused, naming the opcode or global.

use std::collections::HashMap;
use std::sync::Arc;

mod numpy;

use numpy::Global;

use super::opcodes::{self as op, opcode_name};
use super::value::{Dtype, NdArray, Value};

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PickleError {
    #[error(
        "byte {offset}: opcode {opcode:#04x} {name} refused (not needed by numpy pickles; executes code or is unknown)"
    )]
    Opcode { offset: usize, opcode: u8, name: &'static str },
    #[error("byte {offset}: global `{module}.{name}` refused (allowed: numpy array/dtype/scalar reconstruction only)")]
    Global { offset: usize, module: String, name: String },
    #[error("byte {offset}: {reason}")]
    Invalid { offset: usize, reason: String },
    #[error("truncated at byte {offset}: {what}")]
    Truncated { offset: usize, what: &'static str },
}

#[derive(Debug, Clone)]
enum Obj {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Bytes(Arc<Vec<u8>>),
    List(Vec<usize>),
    Tuple(Vec<usize>),
    Dict(Vec<(usize, usize)>),
    Global(Global),
    Dtype(Dtype),
    /// `_reconstruct(ndarray, …)` before its BUILD.
    PendingArray,
    Array(Arc<NdArray>),
}

#[derive(Clone, Copy)]
enum Item {
    Mark,
    Obj(usize),
}

struct Machine<'a> {
    data: &'a [u8],
    pos: usize,
    /// Offset of the opcode being run, for errors.
    at: usize,
    arena: Vec<Obj>,
    stack: Vec<Item>,
    memo: HashMap<u32, usize>,
}

impl<'a> Machine<'a> {
    fn invalid(&self, reason: impl Into<String>) -> PickleError {
        PickleError::Invalid { offset: self.at, reason: reason.into() }
    }

    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], PickleError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.data.len());
        let end = end.ok_or(PickleError::Truncated { offset: self.pos, what })?;
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn u8(&mut self) -> Result<u8, PickleError> {
        Ok(self.take(1, "1-byte argument")?[0])
    }

    fn u32(&mut self) -> Result<u32, PickleError> {
        Ok(u32::from_le_bytes(self.take(4, "4-byte argument")?.try_into().expect("4")))
    }

    fn u64(&mut self) -> Result<u64, PickleError> {
        Ok(u64::from_le_bytes(self.take(8, "8-byte argument")?.try_into().expect("8")))
    }

    fn len_u64(&mut self) -> Result<usize, PickleError> {
        let n = self.u64()?;
        usize::try_from(n).map_err(|_| self.invalid(format!("length {n} too large")))
    }

    fn line(&mut self) -> Result<&'a str, PickleError> {
        let rest = &self.data[self.pos..];
        let nl =
            rest.iter().position(|&b| b == b'\n').ok_or(PickleError::Truncated { offset: self.pos, what: "line" })?;
        self.pos += nl + 1;
        std::str::from_utf8(&rest[..nl]).map_err(|_| self.invalid("GLOBAL line is not UTF-8"))
    }

    fn push(&mut self, obj: Obj) {
        self.arena.push(obj);
        self.stack.push(Item::Obj(self.arena.len() - 1));
    }

    fn pop(&mut self) -> Result<usize, PickleError> {
        match self.stack.pop() {
            Some(Item::Obj(id)) => Ok(id),
            Some(Item::Mark) => Err(self.invalid("unexpected MARK on the stack")),
            None => Err(self.invalid("stack underflow")),
        }
    }

    fn top(&self) -> Result<usize, PickleError> {
        match self.stack.last() {
            Some(Item::Obj(id)) => Ok(*id),
            _ => Err(self.invalid("stack empty or MARK on top")),
        }
    }

    fn pop_mark(&mut self) -> Result<Vec<usize>, PickleError> {
        let mark = self.stack.iter().rposition(|i| matches!(i, Item::Mark)).ok_or_else(|| self.invalid("no MARK"))?;
        let items = self.stack.split_off(mark + 1);
        self.stack.pop();
        Ok(items
            .into_iter()
            .map(|i| if let Item::Obj(id) = i { id } else { unreachable!("marks split off") })
            .collect())
    }

    fn text(&self, id: usize) -> Result<&str, PickleError> {
        match &self.arena[id] {
            Obj::Str(s) => Ok(s),
            _ => Err(self.invalid("expected a str")),
        }
    }

    fn int(&self, id: usize) -> Result<i64, PickleError> {
        match &self.arena[id] {
            Obj::Int(i) => Ok(*i),
            Obj::Bool(b) => Ok(i64::from(*b)),
            _ => Err(self.invalid("expected an int")),
        }
    }

    fn tuple(&self, id: usize) -> Result<Vec<usize>, PickleError> {
        match &self.arena[id] {
            Obj::Tuple(items) => Ok(items.clone()),
            _ => Err(self.invalid("expected a tuple")),
        }
    }

    fn dtype(&self, id: usize) -> Result<Dtype, PickleError> {
        match &self.arena[id] {
            Obj::Dtype(d) => Ok(d.clone()),
            _ => Err(self.invalid("expected a numpy.dtype")),
        }
    }

    fn bytes(&self, id: usize) -> Result<Arc<Vec<u8>>, PickleError> {
        match &self.arena[id] {
            Obj::Bytes(b) => Ok(b.clone()),
            _ => Err(self.invalid("expected bytes (object arrays are refused)")),
        }
    }

    fn shape(&self, id: usize) -> Result<Vec<usize>, PickleError> {
        self.tuple(id)?
            .into_iter()
            .map(|d| usize::try_from(self.int(d)?).map_err(|_| self.invalid("negative dimension")))
            .collect()
    }

    fn step(&mut self, code: u8) -> Result<bool, PickleError> {
        match code {
            op::PROTO => {
                let v = self.u8()?;
                if !(2..=5).contains(&v) {
                    return Err(self.invalid(format!("protocol {v} (2–5 accepted)")));
                }
            }
            op::FRAME => {
                self.u64()?;
            }
            op::STOP => return Ok(true),
            op::MARK => self.stack.push(Item::Mark),
            op::POP => {
                self.stack.pop().ok_or_else(|| self.invalid("POP on empty stack"))?;
            }
            op::POP_MARK => {
                self.pop_mark()?;
            }
            op::DUP => {
                let top = self.top()?;
                self.stack.push(Item::Obj(top));
            }
            op::NONE => self.push(Obj::None),
            op::NEWTRUE => self.push(Obj::Bool(true)),
            op::NEWFALSE => self.push(Obj::Bool(false)),
            op::BININT => {
                let v = self.u32()? as i32;
                self.push(Obj::Int(v.into()));
            }
            op::BININT1 => {
                let v = self.u8()?;
                self.push(Obj::Int(v.into()));
            }
            op::BININT2 => {
                let b = self.take(2, "2-byte argument")?;
                self.push(Obj::Int(u16::from_le_bytes([b[0], b[1]]).into()));
            }
            op::LONG1 => {
                let n = self.u8()? as usize;
                let b = self.take(n, "LONG1 bytes")?;
                if n > 8 {
                    return Err(self.invalid(format!("integer of {n} bytes does not fit i64")));
                }
                let mut buf = if b.last().is_some_and(|&x| x & 0x80 != 0) { [0xff; 8] } else { [0; 8] };
                buf[..n].copy_from_slice(b);
                self.push(Obj::Int(i64::from_le_bytes(buf)));
            }
            op::BINFLOAT => {
                let b = self.take(8, "BINFLOAT")?;
                self.push(Obj::Float(f64::from_be_bytes(b.try_into().expect("8"))));
            }
            op::SHORT_BINUNICODE | op::BINUNICODE | op::BINUNICODE8 => {
                let n = match code {
                    op::SHORT_BINUNICODE => self.u8()? as usize,
                    op::BINUNICODE => self.u32()? as usize,
                    _ => self.len_u64()?,
                };
                let b = self.take(n, "string bytes")?;
                let s = std::str::from_utf8(b).map_err(|_| self.invalid("string is not UTF-8"))?;
                self.push(Obj::Str(s.to_string()));
            }
            op::SHORT_BINBYTES
            | op::BINBYTES
            | op::BINBYTES8
            | op::BYTEARRAY8
            | op::SHORT_BINSTRING
            | op::BINSTRING => {
                let n = match code {
                    op::SHORT_BINBYTES | op::SHORT_BINSTRING => self.u8()? as usize,
                    op::BINBYTES | op::BINSTRING => self.u32()? as usize,
                    _ => self.len_u64()?,
                };
                let b = self.take(n, "bytes")?;
                self.push(Obj::Bytes(Arc::new(b.to_vec())));
            }
            op::EMPTY_LIST => self.push(Obj::List(Vec::new())),
            op::EMPTY_DICT => self.push(Obj::Dict(Vec::new())),
            op::EMPTY_TUPLE => self.push(Obj::Tuple(Vec::new())),
            op::TUPLE => {
                let items = self.pop_mark()?;
                self.push(Obj::Tuple(items));
            }
            op::TUPLE1 | op::TUPLE2 | op::TUPLE3 => {
                let n = (code - op::TUPLE1 + 1) as usize;
                let mut items = (0..n).map(|_| self.pop()).collect::<Result<Vec<_>, _>>()?;
                items.reverse();
                self.push(Obj::Tuple(items));
            }
            op::APPEND | op::APPENDS => {
                let items = if code == op::APPEND { vec![self.pop()?] } else { self.pop_mark()? };
                let list = self.top()?;
                match &mut self.arena[list] {
                    Obj::List(v) => v.extend(items),
                    _ => return Err(self.invalid("APPEND to a non-list")),
                }
            }
            op::SETITEM | op::SETITEMS => {
                let items = if code == op::SETITEM {
                    let v = self.pop()?;
                    vec![self.pop()?, v]
                } else {
                    self.pop_mark()?
                };
                if items.len() % 2 != 0 {
                    return Err(self.invalid("SETITEMS with an odd number of items"));
                }
                let dict = self.top()?;
                let pairs: Vec<(usize, usize)> = items.chunks(2).map(|p| (p[0], p[1])).collect();
                match &mut self.arena[dict] {
                    Obj::Dict(v) => v.extend(pairs),
                    _ => return Err(self.invalid("SETITEM on a non-dict")),
                }
            }
            op::GLOBAL => {
                let module = self.line()?.to_string();
                let name = self.line()?.to_string();
                self.global(&module, &name)?;
            }
            op::STACK_GLOBAL => {
                let name = self.pop()?;
                let module = self.pop()?;
                let (module, name) = (self.text(module)?.to_string(), self.text(name)?.to_string());
                self.global(&module, &name)?;
            }
            op::REDUCE => self.reduce()?,
            op::BUILD => self.build()?,
            op::MEMOIZE => {
                let id = self.top()?;
                self.memo.insert(self.memo.len() as u32, id);
            }
            op::BINPUT | op::LONG_BINPUT => {
                let key = if code == op::BINPUT { self.u8()? as u32 } else { self.u32()? };
                let id = self.top()?;
                self.memo.insert(key, id);
            }
            op::BINGET | op::LONG_BINGET => {
                let key = if code == op::BINGET { self.u8()? as u32 } else { self.u32()? };
                let id = *self.memo.get(&key).ok_or_else(|| self.invalid(format!("memo {key} not set")))?;
                self.stack.push(Item::Obj(id));
            }
            other => return Err(PickleError::Opcode { offset: self.at, opcode: other, name: opcode_name(other) }),
        }
        Ok(false)
    }

    /// Converts the arena object `id` into a tree. `budget` bounds the nodes made, so shared references
    /// (a list holding the same list twice, nested) cannot blow up exponentially.
    fn value(&self, id: usize, depth: usize, budget: &mut usize) -> Result<Value, PickleError> {
        if depth > 64 {
            return Err(self.invalid("nesting deeper than 64 (or a cycle)"));
        }
        *budget = budget.checked_sub(1).ok_or_else(|| self.invalid("shared references expand to too many objects"))?;
        let seq = |ids: &[usize], budget: &mut usize| {
            ids.iter().map(|&i| self.value(i, depth + 1, budget)).collect::<Result<Vec<_>, _>>()
        };
        Ok(match &self.arena[id] {
            Obj::None => Value::None,
            Obj::Bool(b) => Value::Bool(*b),
            Obj::Int(i) => Value::Int(*i),
            Obj::Float(f) => Value::Float(*f),
            Obj::Str(s) => Value::Str(s.clone()),
            Obj::Bytes(b) => Value::Bytes(b.to_vec()),
            Obj::List(v) => Value::List(seq(v, budget)?),
            Obj::Tuple(v) => Value::Tuple(seq(v, budget)?),
            Obj::Dict(pairs) => {
                let mut items = Vec::with_capacity(pairs.len());
                for &(k, v) in pairs {
                    items.push((self.value(k, depth + 1, budget)?, self.value(v, depth + 1, budget)?));
                }
                Value::Dict(items)
            }
            Obj::Dtype(d) => Value::Dtype(d.clone()),
            Obj::Array(a) => Value::Array(a.clone()),
            Obj::Global(g) => return Err(self.invalid(format!("result holds a bare callable {g:?}"))),
            Obj::PendingArray => return Err(self.invalid("numpy array without BUILD state")),
        })
    }
}

/// Unpickles `data` without executing anything.
pub fn unpickle(data: &[u8]) -> Result<Value, PickleError> {
    let mut m = Machine { data, pos: 0, at: 0, arena: Vec::new(), stack: Vec::new(), memo: HashMap::new() };
    loop {
        m.at = m.pos;
        let code = m.u8().map_err(|_| PickleError::Truncated { offset: m.pos, what: "opcode (no STOP)" })?;
        if m.step(code)? {
            break;
        }
    }
    let top = m.pop()?;
    if !m.stack.is_empty() {
        return Err(m.invalid(format!("{} items left on the stack at STOP", m.stack.len())));
    }
    let mut budget = 4 * m.arena.len() + 1024;
    m.value(top, 0, &mut budget)
}
