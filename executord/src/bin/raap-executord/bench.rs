//! `raap-executord bench`: the envelope check's cost per control cycle, MCAP bytes and write time per second
//! of episode (at the daemon's logging rates), and API latency (state, plan, dry-run) on the MuJoCo backend.

use raap_cli::OutputArgs;
use raap_executord::auth::{Scope, TokenFile};
use raap_executord::backend::Backend;
use raap_executord::backend::mujoco::{MujocoBackend, ground_truth_3d};
use raap_executord::client::Client;
use raap_executord::envelope::{Envelope, Sample};
use raap_executord::mcaplog::{EpisodeLog, Topic};
use raap_executord::robot::RobotOptions;
use raap_executord::{ServeOptions, serve};
use raap_sim::Task;
use serde::Serialize;
use serde_json::json;
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Envelope checks timed.
    #[arg(long, default_value_t = 1_000_000)]
    cycles: usize,
    /// Seconds of synthetic episode logged.
    #[arg(long, default_value_t = 20.0)]
    episode_s: f64,
    /// API requests of each kind (plans are slower: a tenth as many, at least 5).
    #[arg(long, default_value_t = 200)]
    requests: usize,
    /// Skip the API part (it starts the MuJoCo backend).
    #[arg(long)]
    no_api: bool,
    /// The MuJoCo scene the API part runs on.
    #[arg(long, default_value = "open_drawer")]
    scene_task: Task,
    /// A memory (index, checkpoint): also time `rgbd` plans through its query engine, on the scene's own frame.
    #[arg(long)]
    memory: Option<std::path::PathBuf>,
}

#[derive(Serialize)]
struct Row {
    what: String,
    n: usize,
    p50: f64,
    p99: f64,
    mean: f64,
    unit: String,
}

fn quantiles(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.99), v.iter().sum::<f64>() / v.len() as f64)
}

fn row(what: &str, v: Vec<f64>, unit: &str) -> Row {
    let n = v.len();
    let (p50, p99, mean) = quantiles(v);
    Row { what: what.into(), n, p50, p99, mean, unit: unit.into() }
}

fn envelope_rows(cycles: usize) -> Vec<Row> {
    let env = Envelope::default_for("ur5e").expect("shipped default");
    let q = [0.1, -1.2, 1.3, -1.6, -1.5, 0.2];
    let qd = [0.1, 0.05, 0.1, 0.2, 0.0, 0.1];
    let cmd = [0.11, -1.19, 1.31, -1.6, -1.5, 0.2];
    let batch = 1000;
    let mut per_batch = Vec::new();
    let mut hits = 0usize;
    for b in 0..cycles.div_ceil(batch) {
        let t0 = Instant::now();
        for k in 0..batch {
            let ee = [0.4 + (b * batch + k) as f64 * 1e-9, 0.1, 0.3];
            let s = Sample {
                q_rad: std::hint::black_box(&q),
                qd_rad_s: Some(&qd),
                ee_m: ee,
                ee_speed_m_s: Some(0.1),
                force_n: Some(12.0),
                q_cmd_rad: Some(&cmd),
            };
            hits += usize::from(env.check_cycle(std::hint::black_box(&s), 1.0, "motion").is_some());
        }
        per_batch.push(t0.elapsed().as_secs_f64() * 1e6 / batch as f64);
    }
    assert_eq!(hits, 0, "the benchmark's sample is inside the envelope");
    vec![row("envelope check per control cycle (6 joints, passing; batches of 1000)", per_batch, "µs")]
}

fn mcap_rows(episode_s: f64) -> anyhow::Result<Vec<Row>> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("bench.mcap");
    let mut log = EpisodeLog::create(&path, Default::default(), 1.0)?;
    let names: Vec<String> = (1..=6).map(|i| format!("joint_{i}")).collect();
    // One 320×240 camera image at the start, as the daemon logs it (a smooth picture, PNG).
    let img = image::RgbImage::from_fn(320, 240, |x, y| image::Rgb([(x % 256) as u8, (y % 256) as u8, 128]));
    let mut png = Vec::new();
    image::DynamicImage::ImageRgb8(img).write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)?;
    let t0 = 1_800_000_000_000_000_000u64;
    log.image(t0, "camera", "png", &png)?;
    let n = (episode_s * 50.0) as usize;
    for k in 0..n {
        let t = t0 + (k as u64) * 20_000_000;
        let s = k as f64 * 0.02;
        let q: Vec<f64> = (0..6).map(|i| (s + i as f64).sin()).collect();
        log.joints(t, &names, &q, &q, &q)?;
        log.transform(t, "world", "ee", [0.4 + 0.01 * s, 0.1, 0.3], [0.0, 0.0, (s * 0.1).sin(), (s * 0.1).cos()])?;
        if k % 50 == 0 {
            log.write(Topic::Events, t, &json!({"event": "tick", "t_s": s}))?;
        }
    }
    let stats = log.finish()?;
    Ok(vec![
        Row {
            what: format!("MCAP bytes per second of episode (50 Hz joints + tf, one PNG; {} s)", episode_s),
            n: stats.messages as usize,
            p50: stats.bytes as f64 / stats.span_s,
            p99: f64::NAN,
            mean: stats.bytes as f64 / stats.span_s,
            unit: "B/s".into(),
        },
        Row {
            what: "MCAP write time per second of episode".into(),
            n: stats.messages as usize,
            p50: stats.write_s / stats.span_s * 1e3,
            p99: f64::NAN,
            mean: stats.write_s / stats.span_s * 1e3,
            unit: "ms/s".into(),
        },
    ])
}

fn time_requests(n: usize, mut f: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<Vec<f64>> {
    let mut v = Vec::with_capacity(n);
    for _ in 0..n {
        let t0 = Instant::now();
        f()?;
        v.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    Ok(v)
}

fn api_rows(requests: usize, task: Task, memory: Option<&std::path::Path>) -> anyhow::Result<Vec<Row>> {
    let perception = match memory {
        Some(m) => Some(raap_executord::perceive::Perception::open(m, None, 3)?),
        None => None,
    };
    let dir = tempfile::tempdir()?;
    let mut tokens = TokenFile::default();
    let (token, _) = tokens.add(Scope::Command, "bench");
    let opts = ServeOptions {
        bind: "127.0.0.1:0".parse()?,
        insecure_bind: false,
        tls: None,
        tokens,
        envelope: None,
        lease_period: Duration::from_secs(30),
        robot: RobotOptions {
            log_dir: dir.path().to_path_buf(),
            log_hz: 50.0,
            hold_s: 0.3,
            idle_refresh: Duration::from_millis(200),
        },
        perception,
    };
    let rt = tokio::runtime::Runtime::new()?;
    let running = rt.block_on(serve(
        opts,
        Box::new(move || {
            MujocoBackend::new(task, 3, 1.0).map(|b| Box::new(b) as Box<dyn Backend>).map_err(|e| e.to_string())
        }),
    ))?;
    let mut c = Client::new(running.addr, Some(&token));
    c.acquire_lease("bench")?;
    let state = time_requests(requests, || {
        anyhow::ensure!(c.get("/v1/state")?.status == 200);
        Ok(())
    })?;
    let (contact, dir3) = ground_truth_3d(task, 3);
    let req = json!({"source": "affordance_3d", "task": task.instruction(), "contact_world_m": contact, "direction_world": dir3});
    let mut ids = Vec::new();
    let plans = time_requests((requests / 10).max(5), || {
        let r = c.post("/v1/plans", &req)?;
        anyhow::ensure!(r.status == 200, "plan: {} {}", r.status, r.body);
        ids.push(r.body["plan"]["id"].as_str().unwrap_or_default().to_string());
        Ok(())
    })?;
    let mut k = 0;
    let dry = time_requests(requests, || {
        let id = &ids[k % ids.len()];
        k += 1;
        anyhow::ensure!(c.post(&format!("/v1/plans/{id}/dry-run"), &json!({}))?.status == 200);
        Ok(())
    })?;
    let mut rows = vec![
        row("API GET /v1/state (loopback, one connection per request)", state, "ms"),
        row("API POST /v1/plans (3D contact + direction: grasps, IK, collision checks)", plans, "ms"),
        row("API POST /v1/plans/{id}/dry-run", dry, "ms"),
    ];
    if memory.is_some() {
        let cam = c.get("/v1/camera")?;
        anyhow::ensure!(cam.status == 200, "camera: {}", cam.body);
        let k = &cam.body["intrinsics"];
        let req = json!({
            "source": "rgbd", "task": task.instruction(),
            "rgb_png_base64": cam.body["png_base64"], "depth_png_base64": cam.body["depth_png_base64"],
            "mask_png_base64": cam.body["mask_png_base64"],
            "intrinsics": [k["fx"], k["fy"], k["cx"], k["cy"]], "world_from_camera": cam.body["world_from_camera"],
        });
        let rgbd = time_requests((requests / 20).max(5), || {
            let r = c.post("/v1/plans", &req)?;
            anyhow::ensure!(r.status == 200, "rgbd plan: {} {}", r.status, r.body);
            Ok(())
        })?;
        rows.push(row(
            "API POST /v1/plans (rgbd: query engine K=3 with the given mask, 3D lifting, then the plan above)",
            rgbd,
            "ms",
        ));
    }
    Ok(rows)
}

pub fn run(a: BenchArgs, out: OutputArgs) -> anyhow::Result<()> {
    let mut rows = envelope_rows(a.cycles);
    rows.extend(mcap_rows(a.episode_s)?);
    if !a.no_api {
        rows.extend(api_rows(a.requests, a.scene_task, a.memory.as_deref())?);
    }
    raap_cli::emit(out, &rows, |rows| {
        let mut s = String::from("| measurement | n | p50 | p99 | mean | unit |\n|---|---|---|---|---|---|\n");
        for r in rows {
            let f = |x: f64| {
                if x.is_nan() {
                    "—".to_string()
                } else if x < 10.0 {
                    format!("{x:.3}")
                } else {
                    format!("{x:.0}")
                }
            };
            s += &format!("| {} | {} | {} | {} | {} | {} |\n", r.what, r.n, f(r.p50), f(r.p99), f(r.mean), r.unit);
        }
        s
    })
}
