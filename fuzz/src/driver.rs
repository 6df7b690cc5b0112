//! The bounded driver: every seed of a target first (each must be accepted, or the seed is stale), then seeded
//! mutations of them until the budget is spent. A panic is a finding (its message and place, the input kept);
//! an input that runs past the hang limit aborts the process naming the target and the input's number; the
//! allocation cap ([`crate::alloc`]) aborts on the first unbounded reservation. Same seed, same inputs: any
//! finding is reproduced by `raap-fuzz run TARGET --seed S`.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, Once};
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand::seq::IndexedRandom;
use serde::Serialize;
use sha2::{Digest, Sha256};

use crate::alloc;
use crate::mutate::mutate;
use crate::targets::{Harness, Target};

/// How long a target runs: whichever limit comes first.
#[derive(Debug, Clone, Copy)]
pub struct Budget {
    pub iterations: u64,
    pub seconds: f64,
}

/// How one run is set up.
#[derive(Debug, Clone)]
pub struct DriveOptions {
    pub budget: Budget,
    pub seed: u64,
    /// Where the seed corpora live (`<corpus>/<target>/*`).
    pub corpus: PathBuf,
    /// A finding's input is written here (`<target>-<sha256 prefix>.bin`), if set.
    pub findings_dir: Option<PathBuf>,
    /// One input running longer than this is a hang: the process aborts.
    pub hang_limit: Duration,
    /// The allocation cap while an input runs (bytes of Rust heap, live).
    pub alloc_cap: usize,
    /// Write each input to `<findings_dir>/<target>.current` before running it (to recover what aborted).
    pub keep_current: bool,
}

/// A panic a reader raised instead of returning an error.
#[derive(Debug, Clone, Serialize)]
pub struct Finding {
    pub input_number: u64,
    pub input_len: usize,
    pub message: String,
    pub input_file: Option<PathBuf>,
}

/// What one target's run tried and found.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub target: String,
    pub seeds: usize,
    pub inputs: u64,
    /// Inputs the reader accepted (mutants that stayed valid, and the seeds).
    pub accepted: u64,
    /// Inputs the reader refused with an error: the expected outcome for a damaged file.
    pub refused: u64,
    pub panics: Vec<Finding>,
    /// Seeds the reader refused: the corpus no longer matches the reader (`raap-fuzz seeds` remakes it).
    pub stale_seeds: Vec<String>,
    /// The highest live Rust heap over any one input (bytes, above what was live before it).
    pub peak_alloc_bytes: usize,
    pub slowest_input_ms: f64,
    pub seconds: f64,
    /// One example error message per distinct first line, up to 8: what a user would read.
    pub sample_errors: Vec<String>,
}

thread_local! {
    static LAST_PANIC: std::cell::RefCell<Option<String>> = const { std::cell::RefCell::new(None) };
}

/// A quiet panic hook that keeps the message and place for the finding (the default one prints to stderr).
fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !crate::targets::in_fuzz_input() {
                return default(info);
            }
            let msg = info
                .payload()
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| info.payload().downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "non-string panic".into());
            let place = info.location().map(|l| format!("{}:{}", l.file(), l.line())).unwrap_or_default();
            LAST_PANIC.with(|p| *p.borrow_mut() = Some(format!("{msg} at {place}")));
        }));
    });
}

/// The current input and when it started, for the watchdog.
type Current = Arc<Mutex<Option<(Instant, String, u64)>>>;

fn start_watchdog(current: Current, limit: Duration) {
    std::thread::spawn(move || {
        loop {
            std::thread::sleep(Duration::from_millis(100));
            let guard = current.lock().unwrap_or_else(|e| e.into_inner());
            if let Some((t0, target, n)) = guard.as_ref()
                && t0.elapsed() > limit
            {
                eprintln!(
                    "raap-fuzz: HANG: target {target} input #{n} ran {:.1} s (limit {:.1} s); \
                     reproduce with the same --seed",
                    t0.elapsed().as_secs_f64(),
                    limit.as_secs_f64()
                );
                std::process::abort();
            }
        }
    });
}

/// The seed files of `target` under `corpus`, sorted by name.
pub fn load_seeds(corpus: &Path, target: &str) -> anyhow::Result<Vec<(String, Vec<u8>)>> {
    let dir = corpus.join(target);
    let mut out = Vec::new();
    let entries = std::fs::read_dir(&dir).map_err(|e| {
        anyhow::anyhow!("{}: cannot list the seed corpus: {e} (raap-fuzz seeds writes it)", dir.display())
    })?;
    for e in entries {
        let path = e?.path();
        if path.is_file() {
            let name = path.file_name().unwrap_or_default().to_string_lossy().into_owned();
            out.push((name, std::fs::read(&path)?));
        }
    }
    out.sort();
    anyhow::ensure!(!out.is_empty(), "{}: no seed files", dir.display());
    Ok(out)
}

/// Inputs that once made a reader panic or over-allocate (`<corpus>/../regressions/<target>/*`): replayed after
/// the seeds on every run; they must be refused, never panic. None is fine.
pub fn load_regressions(corpus: &Path, target: &str) -> anyhow::Result<Vec<(String, Vec<u8>)>> {
    let dir = corpus.parent().unwrap_or(corpus).join("regressions").join(target);
    if !dir.is_dir() {
        return Ok(vec![]);
    }
    let mut out = Vec::new();
    for e in std::fs::read_dir(&dir)? {
        let path = e?.path();
        if path.is_file() {
            out.push((path.file_name().unwrap_or_default().to_string_lossy().into_owned(), std::fs::read(&path)?));
        }
    }
    out.sort();
    Ok(out)
}

/// Runs `target` under `opts`; `progress` is told each input's number.
pub fn drive(target: &Target, opts: &DriveOptions, progress: &dyn Fn(u64)) -> anyhow::Result<Report> {
    install_panic_hook();
    let seeds = load_seeds(&opts.corpus, target.name)?;
    let regressions = load_regressions(&opts.corpus, target.name)?;
    let mut harness = (target.make)()?;
    let current: Current = Arc::new(Mutex::new(None));
    start_watchdog(current.clone(), opts.hang_limit);

    let seed_bytes: Vec<Vec<u8>> = seeds.iter().map(|(_, b)| b.clone()).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(opts.seed);
    let mut report = Report {
        target: target.name.to_string(),
        seeds: seeds.len(),
        inputs: 0,
        accepted: 0,
        refused: 0,
        panics: vec![],
        stale_seeds: vec![],
        peak_alloc_bytes: 0,
        slowest_input_ms: 0.0,
        seconds: 0.0,
        sample_errors: vec![],
    };
    let t0 = Instant::now();
    let mut n: u64 = 0;
    loop {
        let is_seed = (n as usize) < seeds.len();
        let regression = (n as usize).checked_sub(seeds.len()).and_then(|i| regressions.get(i));
        if !is_seed
            && regression.is_none()
            && (n >= opts.budget.iterations || t0.elapsed().as_secs_f64() >= opts.budget.seconds)
        {
            break;
        }
        let input = if is_seed {
            seed_bytes[n as usize].clone()
        } else if let Some((_, bytes)) = regression {
            bytes.clone()
        } else {
            let base = seed_bytes.choose(&mut rng).expect("seeds are not empty");
            mutate(&mut rng, base, &seed_bytes)
        };
        progress(n);
        if let Some(dir) = &opts.findings_dir
            && opts.keep_current
        {
            // An abort (the allocation cap, a hang) leaves no report: this file is the input that caused it.
            let _ = std::fs::create_dir_all(dir);
            let _ = std::fs::write(dir.join(format!("{}.current", target.name)), &input);
        }
        let outcome = run_one(harness.as_mut(), &input, target.name, n, &current, opts.alloc_cap, &mut report);
        match outcome {
            Outcome::Accepted => report.accepted += 1,
            Outcome::Refused(e) => {
                report.refused += 1;
                if is_seed {
                    report.stale_seeds.push(format!("{}: {e}", seeds[n as usize].0));
                }
                let first = e.lines().next().unwrap_or_default().to_string();
                if report.sample_errors.len() < 8 && !report.sample_errors.iter().any(|s| same_kind(s, &first)) {
                    report.sample_errors.push(first);
                }
            }
            Outcome::Panicked(message) => {
                if is_seed {
                    report.stale_seeds.push(format!("{}: panicked: {message}", seeds[n as usize].0));
                }
                if !report.panics.iter().any(|f| f.message == message) {
                    let input_file = save_finding(opts.findings_dir.as_deref(), target.name, &input);
                    report.panics.push(Finding { input_number: n, input_len: input.len(), message, input_file });
                }
            }
        }
        n += 1;
    }
    report.inputs = n;
    report.seconds = t0.elapsed().as_secs_f64();
    Ok(report)
}

/// Two error lines of the same kind: equal up to their first 40 characters (paths and numbers differ after).
fn same_kind(a: &str, b: &str) -> bool {
    a.chars().take(40).eq(b.chars().take(40))
}

enum Outcome {
    Accepted,
    Refused(String),
    Panicked(String),
}

fn run_one(
    harness: &mut dyn Harness,
    input: &[u8],
    target: &str,
    n: u64,
    current: &Current,
    cap: usize,
    report: &mut Report,
) -> Outcome {
    *current.lock().unwrap_or_else(|e| e.into_inner()) = Some((Instant::now(), target.to_string(), n));
    let before = alloc::live();
    alloc::reset_peak();
    alloc::set_cap(before + cap);
    let t = Instant::now();
    crate::targets::set_in_fuzz_input(true);
    let result = catch_unwind(AssertUnwindSafe(|| harness.run(input)));
    crate::targets::set_in_fuzz_input(false);
    let ms = t.elapsed().as_secs_f64() * 1e3;
    alloc::set_cap(0);
    *current.lock().unwrap_or_else(|e| e.into_inner()) = None;
    report.peak_alloc_bytes = report.peak_alloc_bytes.max(alloc::peak().saturating_sub(before));
    report.slowest_input_ms = report.slowest_input_ms.max(ms);
    match result {
        Ok(Ok(())) => Outcome::Accepted,
        Ok(Err(e)) => Outcome::Refused(e),
        Err(_) => Outcome::Panicked(LAST_PANIC.with(|p| p.borrow_mut().take()).unwrap_or_else(|| "panic".into())),
    }
}

fn save_finding(dir: Option<&Path>, target: &str, input: &[u8]) -> Option<PathBuf> {
    let dir = dir?;
    std::fs::create_dir_all(dir).ok()?;
    let hash = hex::encode(&Sha256::digest(input)[..6]);
    let path = dir.join(format!("{target}-{hash}.bin"));
    std::fs::write(&path, input).ok()?;
    Some(path)
}
