use std::process::ExitCode;

/// The command did what was asked.
pub const EXIT_OK: u8 = 0;
/// The command failed: bad input data, a missing or corrupt model, an I/O error.
pub const EXIT_FAILURE: u8 = 1;
/// The command line itself was wrong (clap uses the same code for its parse errors).
pub const EXIT_USAGE: u8 = 2;

/// An error in how the command was called (flags that contradict each other, say): exits with [`EXIT_USAGE`].
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// Runs a binary's body with the shared conventions: tracing set up, the error chain printed to stderr,
/// and the exit code chosen by the error's kind.
pub fn run_main(body: impl FnOnce() -> anyhow::Result<()>) -> ExitCode {
    crate::init_tracing();
    match body() {
        Ok(()) => ExitCode::from(EXIT_OK),
        Err(err) => {
            eprintln!("error: {err:#}");
            if err.downcast_ref::<UsageError>().is_some() {
                ExitCode::from(EXIT_USAGE)
            } else {
                ExitCode::from(EXIT_FAILURE)
            }
        }
    }
}
