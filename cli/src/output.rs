use serde::Serialize;
use std::io::Write;

/// The `--json` flag every raap command takes; flatten it into a clap struct.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct OutputArgs {
    /// Print the result as one JSON document on stdout instead of text.
    #[arg(long, global = true)]
    pub json: bool,
}

/// Prints a result on stdout: pretty JSON with `--json`, else the human text `human` renders.
pub fn emit<T: Serialize>(args: OutputArgs, value: &T, human: impl FnOnce(&T) -> String) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut out, value)?;
        writeln!(out)?;
    } else {
        let text = human(value);
        write!(out, "{text}")?;
        if !text.ends_with('\n') {
            writeln!(out)?;
        }
    }
    Ok(())
}
