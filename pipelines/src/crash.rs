//! Named crash points for the crash drills: `RAAP_CRASH_AT=<point>` aborts the process there (as `kill -9`
//! would, without unwinding or flushing), so a test can stop a run at an exact step instead of by timing.
//! With `RAAP_CRASH_ONCE=<file>` as well, only the first process to get there aborts (it creates the file):
//! a retried task then succeeds, as after a node that died once.

/// Aborts when `RAAP_CRASH_AT` names `point` (and, with `RAAP_CRASH_ONCE`, its file did not exist yet).
pub fn point(point: &str) {
    if !std::env::var("RAAP_CRASH_AT").is_ok_and(|p| p == point) {
        return;
    }
    if let Some(once) = std::env::var_os("RAAP_CRASH_ONCE")
        && std::fs::OpenOptions::new().write(true).create_new(true).open(&once).is_err()
    {
        return;
    }
    eprintln!("RAAP_CRASH_AT={point}: aborting here");
    std::process::abort();
}
