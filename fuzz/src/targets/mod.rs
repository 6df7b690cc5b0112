//! The fuzz targets: one per reader and input file. Each takes the bytes of one file; a folder reader's target
//! puts them into a copy of a real-layout template folder (the other files intact) and reads the folder.
//! A target returns `Err` with the reader's message for an input it refuses; a panic is a finding.

mod bytes;
mod folders;

use std::cell::Cell;
use std::path::{Path, PathBuf};

/// One target's reader, set up once (a template folder copied, say), then run per input.
pub trait Harness {
    fn run(&mut self, input: &[u8]) -> Result<(), String>;
}

/// A closure as a harness.
pub struct FnHarness<F>(pub F);

impl<F: FnMut(&[u8]) -> Result<(), String>> Harness for FnHarness<F> {
    fn run(&mut self, input: &[u8]) -> Result<(), String> {
        (self.0)(input)
    }
}

pub struct Target {
    pub name: &'static str,
    /// The reader under test, as a user would name it.
    pub reads: &'static str,
    pub make: fn() -> anyhow::Result<Box<dyn Harness>>,
}

/// Every target, in the order the table in docs/RELIABILITY.md lists them.
pub fn all() -> Vec<Target> {
    let mut t = bytes::targets();
    t.extend(folders::targets());
    t
}

/// The target called `name`, or an error listing the names.
pub fn find(name: &str) -> anyhow::Result<Target> {
    let mut all = all();
    let names: Vec<&str> = all.iter().map(|t| t.name).collect();
    let names = names.join(", ");
    let i = all
        .iter()
        .position(|t| t.name == name)
        .ok_or_else(|| anyhow::anyhow!("no fuzz target {name:?} (targets: {names})"))?;
    Ok(all.swap_remove(i))
}

/// The checked-in corpora and templates: `fuzz/corpus`.
pub fn default_corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus")
}

/// The real-layout folders the folder targets copy: `fuzz/corpus/_templates/<name>`.
pub fn template(name: &str) -> PathBuf {
    default_corpus().join("_templates").join(name)
}

thread_local! {
    static IN_INPUT: Cell<bool> = const { Cell::new(false) };
}

/// Whether this thread is running a fuzz input (the panic hook keeps quiet then).
pub fn in_fuzz_input() -> bool {
    IN_INPUT.with(Cell::get)
}

pub(crate) fn set_in_fuzz_input(on: bool) {
    IN_INPUT.with(|c| c.set(on));
}

/// Copies the folder `from` to `to` (which must not exist).
pub fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let dest = to.join(e.file_name());
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &dest)?;
        } else {
            std::fs::copy(e.path(), dest)?;
        }
    }
    Ok(())
}

fn text<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}
