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

/// Ends the command with a chosen exit code (the schedulers' conventions: 65 bad input, 75 try again later),
/// after printing `message` to stderr when it is not empty.
#[derive(Debug)]
pub struct ExitWith {
    pub code: u8,
    pub message: String,
}

impl std::fmt::Display for ExitWith {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ExitWith {}

/// Runs a binary's body with the shared conventions: tracing set up, the error chain printed to stderr,
/// and the exit code chosen by the error's kind.
pub fn run_main(body: impl FnOnce() -> anyhow::Result<()>) -> ExitCode {
    crate::init_tracing();
    match body() {
        Ok(()) => ExitCode::from(EXIT_OK),
        Err(err) => {
            if let Some(e) = err.downcast_ref::<ExitWith>() {
                if !e.message.is_empty() {
                    eprintln!("error: {}", e.message);
                }
                return ExitCode::from(e.code);
            }
            eprintln!("error: {err:#}");
            if err.downcast_ref::<UsageError>().is_some() {
                ExitCode::from(EXIT_USAGE)
            } else {
                ExitCode::from(EXIT_FAILURE)
            }
        }
    }
}
