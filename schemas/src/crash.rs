//! Crash points for the crash drills, so a test stops a process at an exact step instead of by timing:
//! - `RAAP_CRASH_AT=<name>` aborts at the named [`point`] (as `kill -9` would: no unwinding, no flushing);
//!   with `RAAP_CRASH_ONCE=<file>` as well, only the first process to get there aborts (it creates the
//!   file), so a retried task then succeeds, as after a node that died once;
//! - `RAAP_CRASH_AT_STEP=<n>` aborts at the n-th durable step of the process (1-based): every named point,
//!   and every file write and rename of [`crate::write_atomic`] and the index's files, is a step;
//! - `RAAP_CRASH_STEP_LOG=<file>` appends each step's name to the file, so a drill learns how many steps a
//!   clean run takes and can then crash it at each one.

use std::io::Write;
use std::sync::atomic::{AtomicU64, Ordering};

static STEPS: AtomicU64 = AtomicU64::new(0);

/// A named crash point; it is also a step.
pub fn point(name: &str) {
    if std::env::var("RAAP_CRASH_AT").is_ok_and(|p| p == name) {
        if let Some(once) = std::env::var_os("RAAP_CRASH_ONCE")
            && std::fs::OpenOptions::new().write(true).create_new(true).open(&once).is_err()
        {
            return step(name);
        }
        eprintln!("RAAP_CRASH_AT={name}: aborting here");
        std::process::abort();
    }
    step(name);
}

/// One durable step: counted, logged, and the process aborts here when it is the `RAAP_CRASH_AT_STEP`-th.
pub fn step(name: &str) {
    let n = STEPS.fetch_add(1, Ordering::SeqCst) + 1;
    if let Some(log) = std::env::var_os("RAAP_CRASH_STEP_LOG")
        && let Ok(mut f) = std::fs::OpenOptions::new().create(true).append(true).open(log)
    {
        let _ = writeln!(f, "{n} {name}");
    }
    if std::env::var("RAAP_CRASH_AT_STEP").is_ok_and(|s| s.trim() == n.to_string()) {
        eprintln!("RAAP_CRASH_AT_STEP={n} ({name}): aborting here");
        std::process::abort();
    }
}
