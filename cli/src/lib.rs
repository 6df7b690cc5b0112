//! Conventions every raap binary shares, so operators meet one behaviour everywhere:
//! - results on stdout (human text, or JSON with `--json`), diagnostics on stderr through `tracing`
//!   (filter with `RUST_LOG`, default `info`);
//! - exit codes: [`EXIT_OK`] 0 success, [`EXIT_FAILURE`] 1 failure, [`EXIT_USAGE`] 2 bad usage (clap's own);
//! - indicatif progress bars on stderr for long work, hidden when stderr is not a terminal.

mod exit;
mod home;
mod output;
mod progress;

pub use exit::{EXIT_FAILURE, EXIT_OK, EXIT_USAGE, ExitWith, UsageError, run_main};
pub use home::find_raap_home;
pub use output::{OutputArgs, emit};
pub use progress::{bar, spinner};

/// Sends `tracing` events to stderr; `RUST_LOG` overrides the `info` default.
pub fn init_tracing() {
    use tracing_subscriber::{EnvFilter, fmt};
    // hnsw_rs narrates every dump and load at info level, lance every dataset open (a first publish logs a
    // "loading … error" for the dataset it is about to create): keep them to warnings unless RUST_LOG asks.
    let filter = EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| EnvFilter::new("info,hnsw_rs=warn,anndists=warn,lance=warn"));
    // A second call (tests that run several mains) is harmless.
    let _ = fmt().with_env_filter(filter).with_writer(std::io::stderr).with_target(false).try_init();
}
