//! A safe reader (and a CPython-compatible writer) for the Python pickles RAM released: dicts, lists,
//! tuples, strings, numbers, numpy arrays and numpy scalars. The reader executes nothing: it knows only
//! the opcodes these files use and a fixed table of numpy reconstruction globals, and refuses anything
//! else by name (e.g. `os.system`).

pub mod opcodes;
mod read;
mod value;
mod write;

pub use read::{PickleError, unpickle};
pub use value::{Dtype, NdArray, Value};
pub use write::{NumpyModule, pickle_protocol4};

#[cfg(test)]
mod tests;
