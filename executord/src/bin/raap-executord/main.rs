//! `raap-executord`: the executor daemon. Serves the API (`--bind`, `--tokens`, `--backend`, `--envelope`),
//! adds tokens (`token add`), checks an envelope file (`envelope check`), and measures itself (`bench`).
//!
//! Exit codes: 0 ok, 1 failure (a backend that cannot start, an unreadable file), 2 usage.

use anyhow::{Context, bail};
use clap::{Parser, Subcommand, ValueEnum};
use raap_cli::{OutputArgs, UsageError, emit, run_main};
use raap_executord::auth::{Scope, TokenFile};
use raap_executord::backend::Backend;
use raap_executord::backend::franka::FrankaBackend;
use raap_executord::backend::mujoco::MujocoBackend;
use raap_executord::robot::RobotOptions;
use raap_executord::{Envelope, ServeOptions, serve};
use raap_sim::Task;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

mod bench;

#[derive(Parser)]
#[command(
    name = "raap-executord",
    version,
    about = "raap's executor daemon: authenticated API, safety envelope, MCAP logs"
)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(flatten)]
    output: OutputArgs,
    #[command(subcommand)]
    cmd: Option<Cmd>,
    #[command(flatten)]
    serve: ServeArgs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum BackendKind {
    /// raap's MuJoCo scene (UR5e + 2F-85 and one object) through raap-executor.
    Mujoco,
    /// A Franka FR3 through franka-rs (libfranka protocol, FCI v10) at --franka-addr.
    Franka,
}

#[derive(clap::Args, Clone)]
struct ServeArgs {
    /// Address to listen on; anything but loopback needs --insecure-bind.
    #[arg(long, default_value = "127.0.0.1:8717")]
    bind: SocketAddr,
    /// Token file (hashes and scopes; `raap-executord token add` writes it).
    #[arg(long)]
    tokens: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "mujoco")]
    backend: BackendKind,
    /// Safety envelope TOML (default: the robot's shipped one, executord/envelopes/).
    #[arg(long)]
    envelope: Option<PathBuf>,
    /// Listen on a non-loopback address without TLS (logs a warning).
    #[arg(long)]
    insecure_bind: bool,
    /// Serve HTTPS: the certificate chain (PEM, leaf first). Needed for a non-loopback --bind.
    #[arg(long, requires = "tls_key")]
    tls_cert: Option<PathBuf>,
    /// The certificate's private key (PEM).
    #[arg(long, requires = "tls_cert")]
    tls_key: Option<PathBuf>,
    /// Heartbeat period of the command lease (s): a lease not renewed within it lapses.
    #[arg(long, default_value_t = 2.0)]
    lease_s: f64,
    /// Where episode MCAP files go (default: $RAAP_HOME/daemon/episodes).
    #[arg(long)]
    log_dir: Option<PathBuf>,
    /// MuJoCo backend: the scene's task and seed.
    #[arg(long, default_value = "open_drawer")]
    task: Task,
    #[arg(long, default_value_t = 3)]
    seed: u64,
    /// Franka backend: the arm's (or franka-sim's) address, `host` or `host:port`.
    #[arg(long, default_value = "172.16.0.2")]
    franka_addr: String,
    /// MuJoCo backend: simulated seconds per wall second (1 = real time).
    #[arg(long, default_value_t = 1.0)]
    sim_speed: f64,
    /// A memory (index and checkpoint beside it): `rgbd` plans go through its query engine.
    #[arg(long)]
    memory: Option<PathBuf>,
    /// The predictor checkpoint (default: MEMORY/checkpoint).
    #[arg(long, requires = "memory")]
    checkpoint: Option<PathBuf>,
    /// References per `rgbd` query when the request does not say.
    #[arg(long, default_value_t = 3)]
    k: usize,
}

#[derive(Subcommand)]
enum Cmd {
    /// Token file management.
    Token {
        #[command(subcommand)]
        cmd: TokenCmd,
    },
    /// Parses an envelope file and prints it as the daemon reads it.
    Envelope {
        /// The TOML file, or `ur5e` / `fr3` for a shipped default.
        file: String,
    },
    /// Prints the MuJoCo scene's ground-truth affordance of (task, seed) as a ready `POST /v1/plans` body.
    GroundTruth {
        #[arg(long, default_value = "open_drawer")]
        task: Task,
        #[arg(long, default_value_t = 3)]
        seed: u64,
    },
    /// Measures the envelope check per control cycle, MCAP writing per second of episode, and (with the
    /// MuJoCo backend) API latency of state, plan and dry-run; prints a table.
    Bench(bench::BenchArgs),
}

#[derive(Subcommand)]
enum TokenCmd {
    /// Makes a token, stores its hash in the file and prints the token (shown only this once).
    Add {
        #[arg(long)]
        tokens: PathBuf,
        #[arg(long, value_enum)]
        scope: Scope,
        /// Who the token is for (shown in `token list`).
        #[arg(long, default_value = "")]
        label: String,
    },
    /// Lists the stored tokens (ids, scopes, labels; never the tokens).
    List {
        #[arg(long)]
        tokens: PathBuf,
    },
}

fn load_envelope(spec: &str) -> anyhow::Result<Envelope> {
    Ok(match spec {
        "ur5e" | "fr3" => Envelope::default_for(spec)?,
        path => Envelope::load(std::path::Path::new(path))?,
    })
}

fn serve_main(a: ServeArgs) -> anyhow::Result<()> {
    let tokens_path = a.tokens.clone().ok_or_else(|| UsageError("--tokens FILE is needed to serve".into()))?;
    let tokens = TokenFile::load(&tokens_path)?;
    if tokens.tokens.is_empty() {
        bail!(UsageError(format!(
            "{}: no tokens; add one with `raap-executord token add --tokens {} --scope command`",
            tokens_path.display(),
            tokens_path.display()
        )));
    }
    if a.lease_s.is_nan() || a.lease_s <= 0.0 {
        bail!(UsageError("--lease-s must be > 0".into()));
    }
    let envelope = a.envelope.as_ref().map(|p| Envelope::load(p)).transpose()?;
    let log_dir = match a.log_dir.clone() {
        Some(d) => d,
        None => raap_cli::find_raap_home()
            .map_err(|cwd| anyhow::anyhow!("no raap home above {} (set RAAP_HOME or --log-dir)", cwd.display()))?
            .join("daemon/episodes"),
    };
    let factory: raap_executord::server::BackendFactory = match a.backend {
        BackendKind::Mujoco => {
            let (task, seed, speed) = (a.task, a.seed, a.sim_speed);
            Box::new(move || {
                MujocoBackend::new(task, seed, speed)
                    .map(|b| Box::new(b) as Box<dyn Backend>)
                    .map_err(|e| e.to_string())
            })
        }
        BackendKind::Franka => {
            let addr = a.franka_addr.clone();
            Box::new(move || {
                FrankaBackend::connect(&addr).map(|b| Box::new(b) as Box<dyn Backend>).map_err(|e| e.to_string())
            })
        }
    };
    let perception = match &a.memory {
        Some(m) => {
            let t = std::time::Instant::now();
            let p = raap_executord::perceive::Perception::open(m, a.checkpoint.as_deref(), a.k)?;
            tracing::info!(memory = %m.display(), seconds = t.elapsed().as_secs_f64(), "query engine open: rgbd plans on");
            Some(p)
        }
        None => None,
    };
    let tls = match (a.tls_cert.clone(), a.tls_key.clone()) {
        (Some(cert), Some(key)) => Some(raap_executord::tls::TlsFiles { cert, key }),
        _ => None,
    };
    let scheme = if tls.is_some() { "https" } else { "http" };
    let opts = ServeOptions {
        tls,
        perception,
        bind: a.bind,
        insecure_bind: a.insecure_bind,
        tokens,
        envelope,
        lease_period: Duration::from_secs_f64(a.lease_s),
        robot: RobotOptions { log_dir, log_hz: 50.0, hold_s: 0.3, idle_refresh: Duration::from_millis(200) },
    };
    let rt = tokio::runtime::Runtime::new()?;
    rt.block_on(async move {
        let mut running = serve(opts, factory).await?;
        eprintln!("raap-executord listening on {scheme}://{}", running.addr);
        tokio::select! {
            _ = tokio::signal::ctrl_c() => { tracing::info!("interrupted: shutting down"); running.shutdown(); }
            _ = &mut running.task => {}
        }
        anyhow::Ok(())
    })
}

fn main() -> ExitCode {
    run_main(|| {
        let cli = Cli::parse();
        match cli.cmd {
            None => serve_main(cli.serve),
            Some(Cmd::Token { cmd: TokenCmd::Add { tokens, scope, label } }) => {
                let mut f = TokenFile::load(&tokens)?;
                let (token, entry) = f.add(scope, &label);
                f.save(&tokens).with_context(|| format!("saving {}", tokens.display()))?;
                let v = serde_json::json!({"token": token, "id": entry.id, "scope": entry.scope, "label": entry.label});
                emit(cli.output, &v, |_| token.clone())
            }
            Some(Cmd::Token { cmd: TokenCmd::List { tokens } }) => {
                let f = TokenFile::load(&tokens)?;
                let rows: Vec<_> = f
                    .tokens
                    .iter()
                    .map(|t| serde_json::json!({"id": t.id, "scope": t.scope, "label": t.label}))
                    .collect();
                emit(cli.output, &rows, |_| {
                    f.tokens.iter().map(|t| format!("{}  {:<7}  {}\n", t.id, t.scope, t.label)).collect()
                })
            }
            Some(Cmd::Envelope { file }) => {
                let e = load_envelope(&file)?;
                emit(cli.output, &e, |e| toml::to_string_pretty(e).unwrap_or_default())
            }
            Some(Cmd::GroundTruth { task, seed }) => {
                let (contact, direction) = raap_executord::backend::mujoco::ground_truth_3d(task, seed);
                let v = serde_json::json!({"source": "affordance_3d", "task": task.instruction(),
                                           "contact_world_m": contact, "direction_world": direction});
                // One line, always JSON: it is a request body.
                println!("{v}");
                Ok(())
            }
            Some(Cmd::Bench(b)) => bench::run(b, cli.output),
        }
    })
}
