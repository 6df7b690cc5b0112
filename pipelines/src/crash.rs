//! Named crash points for the crash drills: `RAAP_CRASH_AT=<point>` aborts the process there (as `kill -9`
//! would, without unwinding or flushing), so a test can stop a run at an exact step instead of by timing.

/// Aborts when `RAAP_CRASH_AT` names `point`.
pub fn point(point: &str) {
    if std::env::var("RAAP_CRASH_AT").is_ok_and(|p| p == point) {
        eprintln!("RAAP_CRASH_AT={point}: aborting here");
        std::process::abort();
    }
}
