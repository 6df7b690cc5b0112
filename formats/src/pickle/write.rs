//! A protocol-4 pickler for [`Value`] trees that writes what CPython's C pickler writes for the same
//! Python objects (dicts, lists, tuples, str, int, numpy arrays and numpy float64 scalars): the same
//! opcodes, memo (MEMOIZE / BINGET for objects CPython shares: globals, dtypes, 1-byte bytes and 1-char
//! strings), 64 KiB frames, and large bytes written outside frames. Used to make RAM-layout fixtures;
//! the test against real Python checks byte equality.

use std::collections::HashMap;

use super::opcodes as op;
use super::value::{Dtype, NdArray, Value};

/// Which numpy module path the globals name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NumpyModule {
    /// `numpy.core.multiarray` (numpy 1.x — what RAM's released files name).
    #[default]
    Core,
    /// `numpy._core.multiarray` (numpy ≥ 2).
    UnderscoreCore,
}

const FRAME_SIZE_TARGET: usize = 64 * 1024;
const FRAME_HEADER_SIZE: usize = 9;
const FRAME_SIZE_MIN: usize = 4;
const BATCH_SIZE: usize = 1000;

/// A deferred save of one tuple item.
type SaveFn<'a> = Box<dyn Fn(&mut Pickler) + 'a>;

#[derive(Hash, PartialEq, Eq)]
enum Shared {
    Global(&'static str, &'static str),
    Str(String),
    Bytes(Vec<u8>),
    Dtype(String),
}

struct Pickler {
    out: Vec<u8>,
    /// Start of the open frame's reserved header in `out`.
    frame_start: Option<usize>,
    framing: bool,
    memo_len: u32,
    shared: HashMap<Shared, u32>,
    multiarray: &'static str,
    floats_as_numpy: bool,
}

impl Pickler {
    fn write(&mut self, bytes: &[u8]) {
        if self.framing && self.frame_start.is_none() {
            self.frame_start = Some(self.out.len());
            self.out.extend_from_slice(&[0; FRAME_HEADER_SIZE]);
        }
        self.out.extend_from_slice(bytes);
    }

    fn commit_frame(&mut self) {
        let Some(start) = self.frame_start.take() else { return };
        let len = self.out.len() - start - FRAME_HEADER_SIZE;
        if len >= FRAME_SIZE_MIN {
            self.out[start] = op::FRAME;
            self.out[start + 1..start + FRAME_HEADER_SIZE].copy_from_slice(&(len as u64).to_le_bytes());
        } else {
            self.out.drain(start..start + FRAME_HEADER_SIZE);
        }
    }

    /// CPython checks the frame size at the start of every object it saves.
    fn boundary(&mut self) {
        if let Some(start) = self.frame_start
            && self.out.len() - start - FRAME_HEADER_SIZE >= FRAME_SIZE_TARGET
        {
            self.commit_frame();
        }
    }

    /// A header + payload; payloads of 64 KiB or more go outside any frame.
    fn write_bytes(&mut self, header: &[u8], payload: &[u8]) {
        if payload.len() >= FRAME_SIZE_TARGET {
            self.commit_frame();
            self.out.extend_from_slice(header);
            self.out.extend_from_slice(payload);
        } else {
            self.write(header);
            self.write(payload);
        }
    }

    fn memoize(&mut self) -> u32 {
        self.write(&[op::MEMOIZE]);
        self.memo_len += 1;
        self.memo_len - 1
    }

    fn get(&mut self, index: u32) {
        match u8::try_from(index) {
            Ok(i) => self.write(&[op::BINGET, i]),
            Err(_) => {
                self.write(&[op::LONG_BINGET]);
                self.write(&index.to_le_bytes());
            }
        }
    }

    /// Emits a memo hit for an object CPython would share, or saves it with `save` and remembers it.
    fn shared(&mut self, key: Shared, save: impl FnOnce(&mut Self) -> u32) {
        self.boundary();
        if let Some(&i) = self.shared.get(&key) {
            return self.get(i);
        }
        let index = save(self);
        self.shared.insert(key, index);
    }

    fn save_str(&mut self, s: &str) {
        // CPython caches the empty and one-latin-1-char strings, so they are one object (a memo hit).
        if s.chars().count() <= 1 && s.chars().all(|c| u32::from(c) < 256) {
            return self.shared(Shared::Str(s.to_string()), |p| p.save_str_body(s));
        }
        self.boundary();
        self.save_str_body(s);
    }

    fn save_str_body(&mut self, s: &str) -> u32 {
        let b = s.as_bytes();
        match b.len() {
            n if n <= 0xff => self.write_bytes(&[op::SHORT_BINUNICODE, n as u8], b),
            n if n <= 0xffff_ffff => self.write_bytes(&[&[op::BINUNICODE][..], &(n as u32).to_le_bytes()].concat(), b),
            n => self.write_bytes(&[&[op::BINUNICODE8][..], &(n as u64).to_le_bytes()].concat(), b),
        }
        self.memoize()
    }

    fn save_bytes(&mut self, b: &[u8]) {
        if b.len() <= 1 {
            return self.shared(Shared::Bytes(b.to_vec()), |p| p.save_bytes_body(b));
        }
        self.boundary();
        self.save_bytes_body(b);
    }

    fn save_bytes_body(&mut self, b: &[u8]) -> u32 {
        match b.len() {
            n if n <= 0xff => self.write_bytes(&[op::SHORT_BINBYTES, n as u8], b),
            n if n <= 0xffff_ffff => self.write_bytes(&[&[op::BINBYTES][..], &(n as u32).to_le_bytes()].concat(), b),
            n => self.write_bytes(&[&[op::BINBYTES8][..], &(n as u64).to_le_bytes()].concat(), b),
        }
        self.memoize()
    }

    fn save_int(&mut self, v: i64) {
        self.boundary();
        match v {
            0..=0xff => self.write(&[op::BININT1, v as u8]),
            0x100..=0xffff => self.write(&[&[op::BININT2][..], &(v as u16).to_le_bytes()].concat()),
            _ if i32::try_from(v).is_ok() => self.write(&[&[op::BININT][..], &(v as i32).to_le_bytes()].concat()),
            _ => {
                // Python's encode_long: minimal little-endian two's complement.
                let mut b = v.to_le_bytes().to_vec();
                while b.len() > 1 {
                    let (last, prev) = (b[b.len() - 1], b[b.len() - 2]);
                    if (last == 0 && prev & 0x80 == 0) || (last == 0xff && prev & 0x80 != 0) {
                        b.pop();
                    } else {
                        break;
                    }
                }
                self.write(&[op::LONG1, b.len() as u8]);
                self.write(&b);
            }
        }
    }

    fn save_global(&mut self, module: &'static str, name: &'static str) {
        self.shared(Shared::Global(module, name), |p| {
            p.shared(Shared::Str(module.to_string()), |p| p.save_str_body(module));
            p.shared(Shared::Str(name.to_string()), |p| p.save_str_body(name));
            p.write(&[op::STACK_GLOBAL]);
            p.memoize()
        });
    }

    /// `(a, b, …)` of already-written items: CPython's TUPLE1..3 or MARK … TUPLE, memoized.
    fn save_tuple(&mut self, items: &[&dyn Fn(&mut Self)]) {
        self.boundary();
        if items.is_empty() {
            return self.write(&[op::EMPTY_TUPLE]);
        }
        if items.len() > 3 {
            self.write(&[op::MARK]);
        }
        for item in items {
            item(self);
        }
        match items.len() {
            1 => self.write(&[op::TUPLE1]),
            2 => self.write(&[op::TUPLE2]),
            3 => self.write(&[op::TUPLE3]),
            _ => self.write(&[op::TUPLE]),
        }
        self.memoize();
    }

    fn save_dtype(&mut self, d: &Dtype) {
        let order = if d.itemsize == 1 {
            '|'
        } else if d.is_little_endian() {
            '<'
        } else {
            '>'
        };
        let code = d.code();
        self.shared(Shared::Dtype(format!("{order}{code}")), |p| {
            p.save_global("numpy", "dtype");
            p.save_tuple(&[&|p| p.save_str(&code), &|p| p.save_bool(false), &|p| p.save_bool(true)]);
            p.write(&[op::REDUCE]);
            let index = p.memoize();
            let order = order.to_string();
            p.save_tuple(&[
                &|p| p.save_int(3),
                &|p| p.save_str(&order),
                &|p| p.save_none(),
                &|p| p.save_none(),
                &|p| p.save_none(),
                &|p| p.save_int(-1),
                &|p| p.save_int(-1),
                &|p| p.save_int(0),
            ]);
            p.write(&[op::BUILD]);
            index
        });
    }

    fn save_bool(&mut self, b: bool) {
        self.boundary();
        self.write(&[if b { op::NEWTRUE } else { op::NEWFALSE }]);
    }

    fn save_none(&mut self) {
        self.boundary();
        self.write(&[op::NONE]);
    }

    fn save_array(&mut self, a: &NdArray) {
        self.boundary();
        let multiarray = self.multiarray;
        self.save_global(multiarray, "_reconstruct");
        self.save_tuple(&[&|p| p.save_global("numpy", "ndarray"), &|p| p.save_tuple(&[&|p| p.save_int(0)]), &|p| {
            p.save_bytes(b"b")
        }]);
        self.write(&[op::REDUCE]);
        self.memoize();
        let shape: Vec<SaveFn<'_>> = a
            .shape
            .iter()
            .map(|&d| Box::new(move |p: &mut Self| p.save_int(d as i64)) as Box<dyn Fn(&mut Self)>)
            .collect();
        let shape_refs: Vec<&dyn Fn(&mut Self)> = shape.iter().map(|b| b.as_ref()).collect();
        self.save_tuple(&[
            &|p| p.save_int(1),
            &|p| p.save_tuple(&shape_refs),
            &|p| p.save_dtype(&a.dtype),
            &|p| p.save_bool(a.fortran_order),
            &|p| p.save_bytes(&a.data),
        ]);
        self.write(&[op::BUILD]);
    }

    fn save_numpy_f64(&mut self, v: f64) {
        self.boundary();
        let multiarray = self.multiarray;
        self.save_global(multiarray, "scalar");
        let f8 = Dtype { kind: 'f', itemsize: 8, byteorder: '<' };
        self.save_tuple(&[&|p| p.save_dtype(&f8), &|p| p.save_bytes(&v.to_le_bytes())]);
        self.write(&[op::REDUCE]);
        self.memoize();
    }

    fn save(&mut self, v: &Value) {
        match v {
            Value::None => self.save_none(),
            Value::Bool(b) => self.save_bool(*b),
            Value::Int(i) => self.save_int(*i),
            Value::Float(f) if self.floats_as_numpy => self.save_numpy_f64(*f),
            Value::Float(f) => {
                self.boundary();
                self.write(&[&[op::BINFLOAT][..], &f.to_be_bytes()].concat());
            }
            Value::Str(s) => self.save_str(s),
            Value::Bytes(b) => self.save_bytes(b),
            Value::Tuple(items) => {
                let fs: Vec<SaveFn<'_>> =
                    items.iter().map(|x| Box::new(move |p: &mut Self| p.save(x)) as Box<dyn Fn(&mut Self)>).collect();
                let refs: Vec<&dyn Fn(&mut Self)> = fs.iter().map(|b| b.as_ref()).collect();
                self.save_tuple(&refs);
            }
            Value::List(items) => {
                self.boundary();
                self.write(&[op::EMPTY_LIST]);
                self.memoize();
                self.batched(items.len(), op::APPEND, op::APPENDS, |p, i| p.save(&items[i]));
            }
            Value::Dict(items) => {
                self.boundary();
                self.write(&[op::EMPTY_DICT]);
                self.memoize();
                self.batched(items.len(), op::SETITEM, op::SETITEMS, |p, i| {
                    p.save(&items[i].0);
                    p.save(&items[i].1);
                });
            }
            Value::Array(a) => self.save_array(a),
            Value::Dtype(d) => self.save_dtype(d),
        }
    }

    /// CPython's batch_list_exact / batch_dict_exact: one item → APPEND/SETITEM, else MARK batches of 1000.
    fn batched(&mut self, n: usize, one: u8, many: u8, save: impl Fn(&mut Self, usize)) {
        if n == 1 {
            save(self, 0);
            return self.write(&[one]);
        }
        for start in (0..n).step_by(BATCH_SIZE) {
            self.write(&[op::MARK]);
            for i in start..(start + BATCH_SIZE).min(n) {
                save(self, i);
            }
            self.write(&[many]);
        }
    }
}

/// Pickles `value` with protocol 4 as CPython would; with `floats_as_numpy`, every float is written as a
/// `numpy.float64` scalar (as RAM's `traj` points are).
pub fn pickle_protocol4(value: &Value, numpy: NumpyModule, floats_as_numpy: bool) -> Vec<u8> {
    let multiarray = match numpy {
        NumpyModule::Core => "numpy.core.multiarray",
        NumpyModule::UnderscoreCore => "numpy._core.multiarray",
    };
    let mut p = Pickler {
        out: vec![op::PROTO, 4],
        frame_start: None,
        framing: true,
        memo_len: 0,
        shared: HashMap::new(),
        multiarray,
        floats_as_numpy,
    };
    p.save(value);
    p.write(&[op::STOP]);
    p.commit_frame();
    p.out
}
