//! Crash drills by step count (`RAAP_CRASH_AT_STEP`, raap_schemas::crash): `raap-ingest`, `raap-index build`,
//! `raap-pipeline publish` and `raap-pipeline run` each run clean once to count their durable steps, then are
//! aborted (as `kill -9` would) at every one of those steps. While each aborted run runs, a reader opens what
//! it writes in a loop; after the abort, what is on disk must be the previous version or the new one, never
//! a half-written one; and the next run must converge to the clean run's memory, index and dataset (same ids,
//! same content). A full disk (a real tmpfs) gives a clear error naming the file and keeps the previous version.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use crate::run::{dataset_ids, farm, memory_contents, stderr};
use crate::support::{copy_tree, pipeline_bin, sim_episode_dirs};
use raap_pipelines::{DatasetLocation, dataset, rt};
use raap_schemas::MemoryDir;

fn bin(name: &str) -> PathBuf {
    let p = pipeline_bin().with_file_name(name);
    assert!(p.exists(), "{}: not built (cargo nextest run --workspace builds every binary)", p.display());
    p
}

/// What one drill tried.
#[derive(Debug)]
struct DrillReport {
    steps: usize,
    reader_checks: usize,
}

/// Runs the drill: `prepare` makes a fresh working folder, `command` the process to crash, `consistent` what a
/// reader must find at any moment, `snapshot` what a finished run must leave.
fn drill(
    name: &str,
    prepare: &dyn Fn(&Path),
    command: &dyn Fn(&Path) -> Command,
    consistent: &(dyn Fn(&Path) -> Result<(), String> + Sync),
    snapshot: &dyn Fn(&Path) -> String,
) -> DrillReport {
    let tmp = tempfile::tempdir().unwrap();
    let clean = tmp.path().join("clean");
    std::fs::create_dir_all(&clean).unwrap();
    prepare(&clean);
    let log = tmp.path().join("steps.log");
    let o = command(&clean).env("RAAP_CRASH_STEP_LOG", &log).output().unwrap();
    assert!(o.status.success(), "{name}: the clean run failed: {}", stderr(&o));
    let steps = std::fs::read_to_string(&log).unwrap_or_default().lines().count();
    assert!(steps > 0, "{name}: the clean run took no durable step");
    let want = snapshot(&clean);
    let checks = AtomicUsize::new(0);
    for n in 1..=steps {
        let work = tmp.path().join(format!("crash-{n}"));
        std::fs::create_dir_all(&work).unwrap();
        prepare(&work);
        let running = AtomicBool::new(true);
        let seen: Vec<String> = std::thread::scope(|s| {
            let reader = s.spawn(|| {
                let mut bad = vec![];
                while running.load(Ordering::SeqCst) {
                    if let Err(e) = consistent(&work) {
                        bad.push(e);
                    }
                    checks.fetch_add(1, Ordering::Relaxed);
                    std::thread::sleep(Duration::from_millis(5));
                }
                bad
            });
            let o = command(&work).env("RAAP_CRASH_AT_STEP", n.to_string()).output().unwrap();
            running.store(false, Ordering::SeqCst);
            let err = stderr(&o);
            assert!(!o.status.success(), "{name}: step {n} of {steps} did not abort\n{err}");
            assert!(err.contains(&format!("RAAP_CRASH_AT_STEP={n} ")), "{name}: step {n}: {err}");
            reader.join().unwrap()
        });
        assert!(seen.is_empty(), "{name}: crashed at step {n}, a reader saw: {:?}", &seen[..seen.len().min(3)]);
        consistent(&work).unwrap_or_else(|e| panic!("{name}: after the crash at step {n}: {e}"));
        let o = command(&work).output().unwrap();
        assert!(o.status.success(), "{name}: the run after the crash at step {n} failed: {}", stderr(&o));
        assert_eq!(snapshot(&work), want, "{name}: the run after the crash at step {n} did not converge");
        let _ = std::fs::remove_dir_all(&work);
    }
    let r = DrillReport { steps, reader_checks: checks.into_inner() };
    eprintln!("crash drill {name}: {} steps, each crashed and recovered; {} reader checks", r.steps, r.reader_checks);
    r
}

/// A memory, if there is one, opens and every part reads (checksums included).
fn memory_consistent(memory: &Path) -> Result<(), String> {
    if !memory.join("manifest.json").exists() {
        return Ok(());
    }
    let m = MemoryDir::open(memory).map_err(|e| format!("memory: {e}"))?;
    let rows = m.entries().map_err(|e| format!("memory entries: {e}"))?.len();
    if rows != m.manifest().rows {
        return Err(format!("memory: {rows} rows, the manifest says {}", m.manifest().rows));
    }
    Ok(())
}

/// The index, if it has a header, opens — or is refused as stale against a memory that moved on; never a
/// damaged file.
fn index_consistent(memory: &Path) -> Result<(), String> {
    if !memory.join("index/header.json").exists() {
        return Ok(());
    }
    match raap_index::Index::open(memory) {
        Ok(_) => Ok(()),
        Err(e) => {
            let e = e.to_string();
            if e.contains("damaged") || e.contains("disagrees") || e.contains("cannot read") {
                Err(format!("index: {e}"))
            } else {
                Ok(())
            }
        }
    }
}

/// The dataset, if one exists, opens at its latest version and holds each entry once.
fn dataset_consistent(path: &Path, allowed: &[usize]) -> Result<(), String> {
    // A dataset exists once a version's manifest does (Lance writes it last).
    let has_version = std::fs::read_dir(path.join("_versions"))
        .into_iter()
        .flatten()
        .flatten()
        .any(|e| e.file_name().to_string_lossy().ends_with(".manifest"));
    if !has_version {
        return Ok(());
    }
    let ids = std::panic::catch_unwind(|| dataset_ids(path)).map_err(|_| "dataset: cannot be read".to_string())?;
    let mut dedup = ids.clone();
    dedup.dedup();
    if dedup.len() != ids.len() {
        return Err(format!("dataset: {} rows, {} distinct ids", ids.len(), dedup.len()));
    }
    if !allowed.contains(&ids.len()) {
        return Err(format!("dataset: {} rows, expected one of {allowed:?}", ids.len()));
    }
    Ok(())
}

fn ingest(work: &Path) -> Command {
    let mut c = Command::new(bin("raap-ingest"));
    c.args(["droid-raw"]).arg(work.join("raw")).arg("--out").arg(work.join("memory"));
    c.args(["--segmenter", "saliency", "--part-rows", "1"]);
    c
}

/// Episodes `range` of the simulated set, copied into `work/raw`.
fn raw_episodes(work: &Path, range: std::ops::Range<usize>) {
    for d in &sim_episode_dirs()[range] {
        copy_tree(d, &work.join("raw").join(d.file_name().unwrap()));
    }
}

fn index_build(work: &Path) -> Command {
    let mut c = Command::new(bin("raap-index"));
    c.arg("build").arg("--memory").arg(work.join("memory"));
    c
}

fn publish(work: &Path) -> Command {
    let mut c = Command::new(pipeline_bin());
    c.arg("publish").arg("--memory").arg(work.join("memory")).arg("--dataset").arg(work.join("raap.lance"));
    c
}

fn succeed(mut c: Command) {
    let o = c.output().unwrap();
    assert!(o.status.success(), "{c:?}: {}", stderr(&o));
}

/// A working folder whose memory had two episodes when `then` ran on it (building an index, publishing),
/// and has three now: the state a crashed rebuild or republish starts from.
fn grown_after(then: fn(&Path) -> Command) -> tempfile::TempDir {
    let base = tempfile::tempdir().unwrap();
    raw_episodes(base.path(), 0..2);
    succeed(ingest(base.path()));
    succeed(then(base.path()));
    raw_episodes(base.path(), 2..3);
    succeed(ingest(base.path()));
    base
}

/// The dataset's rows as text, sorted by entry id: ids, contacts, directions, tasks and the embedding's first
/// values (what a converged republish must reproduce exactly, each row once).
fn dataset_contents(path: &Path) -> String {
    use arrow::util::display::array_value_to_string;
    let loc = DatasetLocation::new(path.to_str().unwrap());
    let cols = ["entry_id", "contact_frame_px", "direction", "task", "embedding_model"];
    let batch = rt::block_on(async {
        let ds = dataset::open(&loc, None).await.unwrap();
        ds.scan().project(&cols).unwrap().try_into_batch().await.unwrap()
    });
    let mut rows: Vec<String> = (0..batch.num_rows())
        .map(|i| {
            let cells: Vec<String> = batch.columns().iter().map(|c| array_value_to_string(c, i).unwrap()).collect();
            cells.join(" | ")
        })
        .collect();
    rows.sort();
    rows.join("\n")
}

fn contents(memory: &Path) -> String {
    format!("{:?}", memory_contents(memory))
}

#[test]
fn ingest_killed_at_every_step_converges() {
    // A memory of one episode exists; the run adds two more.
    let base = tempfile::tempdir().unwrap();
    raw_episodes(base.path(), 0..1);
    succeed(ingest(base.path()));
    let prepare = |w: &Path| {
        copy_tree(&base.path().join("memory"), &w.join("memory"));
        raw_episodes(w, 0..3);
    };
    let r = drill("raap-ingest", &prepare, &ingest, &|w| memory_consistent(&w.join("memory")), &|w| {
        contents(&w.join("memory"))
    });
    assert!(r.steps >= 4, "{r:?}");
}

#[test]
fn index_build_killed_at_every_step_converges() {
    // An index of two episodes exists; the memory has grown by a third.
    let base = grown_after(index_build);
    let prepare = |w: &Path| copy_tree(&base.path().join("memory"), &w.join("memory"));
    let snapshot = |w: &Path| {
        let index = raap_index::Index::open(w.join("memory")).unwrap();
        let q: Vec<f32> = MemoryDir::open(w.join("memory")).unwrap().entries().unwrap()[0].embedding.clone();
        let hits = index.search_rows(&q, &[], 3, Default::default()).0;
        // The vectors and ids files byte for byte (their CRC-32C); the graphs are built with random levels.
        let h = raap_index::read_header(&w.join("memory")).unwrap();
        let sums: Vec<_> = ["vectors.f32", "ids.txt", "task_rows.u32", "task_text.f32"].map(|f| h.files[f]).into();
        format!("{} rows, {sums:?}, top-3 {:?}", index.len(), hits.iter().map(|h| h.row).collect::<Vec<_>>())
    };
    let r = drill("raap-index build", &prepare, &index_build, &|w| index_consistent(&w.join("memory")), &snapshot);
    assert!(r.steps >= 4, "{r:?}");
}

#[test]
fn publish_killed_at_every_step_converges() {
    // A dataset of two episodes exists; the memory has three.
    let base = grown_after(publish);
    let prepare = |w: &Path| {
        copy_tree(&base.path().join("memory"), &w.join("memory"));
        copy_tree(&base.path().join("raap.lance"), &w.join("raap.lance"));
    };
    let r = drill(
        "raap-pipeline publish",
        &prepare,
        &publish,
        &|w| dataset_consistent(&w.join("raap.lance"), &[2, 3]),
        &|w| dataset_contents(&w.join("raap.lance")),
    );
    assert!(r.steps >= 2, "{r:?}");
}

#[test]
fn pipeline_run_killed_at_every_step_converges() {
    // The pipeline file names its folders relative to itself, so a copy of the farm is a farm.
    let prepare = |w: &Path| copy_tree(&farm(0..2).root, w);
    let run = |w: &Path| {
        let mut c = Command::new(pipeline_bin());
        c.arg("run").arg(w.join("nightly.toml")).args(["--part-rows", "1"]);
        c
    };
    let consistent = |w: &Path| {
        memory_consistent(&w.join("memory"))?;
        index_consistent(&w.join("memory"))?;
        dataset_consistent(&w.join("raap.lance"), &[0, 2])
    };
    let snapshot = |w: &Path| format!("{}\n{}", contents(&w.join("memory")), dataset_contents(&w.join("raap.lance")));
    let r = drill("raap-pipeline run", &prepare, &run, &consistent, &snapshot);
    assert!(r.steps >= 6, "{r:?}");
}

/// A small tmpfs, mounted for the test and unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(at: &Path, size: &str) -> Tmpfs {
        std::fs::create_dir_all(at).unwrap();
        let o = Command::new("mount").args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"]).arg(at).output();
        let o = o.expect("mount runs");
        assert!(o.status.success(), "mount tmpfs (needs root): {}", String::from_utf8_lossy(&o.stderr));
        Tmpfs(at.to_path_buf())
    }

    /// Fills the file system but `leave` bytes.
    fn fill(&self, leave: u64) {
        let avail = fs_avail(&self.0);
        let filler = self.0.join("filler");
        let f = std::fs::File::create(&filler).unwrap();
        use std::io::Write;
        let mut w = std::io::BufWriter::new(f);
        let chunk = vec![0u8; 4096];
        let mut left = avail.saturating_sub(leave);
        while left >= 4096 {
            w.write_all(&chunk).unwrap();
            left -= 4096;
        }
        w.flush().unwrap();
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

fn fs_avail(p: &Path) -> u64 {
    let o = Command::new("df").args(["--output=avail", "-B1"]).arg(p).output().unwrap();
    String::from_utf8_lossy(&o.stdout).lines().nth(1).unwrap().trim().parse().unwrap()
}

fn temp_leftovers(dir: &Path) -> Vec<PathBuf> {
    let mut out = vec![];
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(temp_leftovers(&p));
        } else if p.file_name().is_some_and(|n| n.to_string_lossy().ends_with(".tmp")) {
            out.push(p);
        }
    }
    out
}

#[test]
fn a_full_disk_gives_a_clear_error_and_keeps_the_previous_version() {
    let base = tempfile::tempdir().unwrap();
    raw_episodes(base.path(), 0..3);
    let disk = Tmpfs::mount(&base.path().join("disk"), "64m");
    // The previous version: a memory of one episode with its index and dataset, on the small disk.
    let w = disk.0.join("work");
    raw_episodes(&w, 0..1);
    succeed(ingest(&w));
    succeed(index_build(&w));
    succeed(publish(&w));
    let before = contents(&w.join("memory"));
    let before_ids = dataset_ids(&w.join("raap.lance"));
    raw_episodes(&w, 1..3);

    disk.fill(16 << 10);
    let o = ingest(&w).output().unwrap();
    let err = stderr(&o);
    eprintln!(
        "full disk, raap-ingest: {}",
        err.lines().filter(|l| l.contains("error")).collect::<Vec<_>>().join(" | ")
    );
    assert_eq!(o.status.code(), Some(1), "{err}");
    let error_line = err.lines().find(|l| l.starts_with("error:")).unwrap_or_default();
    assert_eq!(error_line.matches("No space left on device").count(), 1, "said once: {error_line}");
    assert!(error_line.contains(&format!("{}/memory/entries/part-", w.display())), "names the file: {error_line}");
    assert_eq!(contents(&w.join("memory")), before, "the previous memory is intact");
    assert!(raap_index::Index::open(w.join("memory")).is_ok(), "the previous index still opens");
    assert!(temp_leftovers(&w).is_empty(), "temp files left: {:?}", temp_leftovers(&w));

    // Room for the memory, none for the dataset's new version.
    std::fs::remove_file(disk.0.join("filler")).unwrap();
    succeed(ingest(&w));
    succeed(index_build(&w));
    disk.fill(16 << 10);
    let o = publish(&w).output().unwrap();
    let err = stderr(&o);
    eprintln!("full disk, raap-pipeline publish: {}", err.lines().last().unwrap_or_default());
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("No space left on device") || err.to_lowercase().contains("no space"), "{err}");
    assert_eq!(dataset_ids(&w.join("raap.lance")), before_ids, "the previous dataset version is intact");

    // With room again, the same commands finish.
    std::fs::remove_file(disk.0.join("filler")).unwrap();
    succeed(publish(&w));
    assert_eq!(dataset_ids(&w.join("raap.lance")).len(), 3);
}
