//! `raap-ingest <source> <input> --out <memory-dir>`: dataset episodes into an affordance memory.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use raap_cli::{OutputArgs, UsageError, emit, run_main};
use raap_formats::droid::{CropFrame, DroidOptions, ExteriorCamera, RotationConvention, load_intrinsics_json};
use raap_formats::{Candidate, EpisodeError};
use raap_ingest::{IngestOptions, SegmenterChoice, Summary, ingest, load_models};

const EXIT_HELP: &str = "\
Exit codes:
  0  the run finished: entries written, or everything already in the memory. Rejected episodes do not
     change this: they are counted in the summary and listed in <memory>/rejects.jsonl.
  1  failure: the input cannot be opened at all (missing folder, no shards), it holds no episode, every
     candidate was rejected, a model is missing or corrupt, or the memory folder cannot be written.
  2  usage error (bad flags or arguments).";

#[derive(Parser)]
#[command(
    name = "raap-ingest",
    version,
    about = "Turn dataset episodes into an affordance memory (segmented crop, contact, direction, embedding, task)",
    after_help = EXIT_HELP
)]
struct Cli {
    #[command(flatten)]
    out: OutputArgs,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// DROID in RLDS/TFDS form: a folder with features.json, dataset_info.json and *.tfrecord-* shards.
    #[command(after_help = EXIT_HELP)]
    DroidRlds {
        /// The TFDS folder.
        input: PathBuf,
        #[command(flatten)]
        droid: DroidArgs,
        #[command(flatten)]
        common: Common,
    },
    /// DROID raw release: episode folders (metadata_*.json, trajectory.h5, recordings/MP4/<serial>.mp4) under
    /// INPUT (or INPUT itself).
    #[command(after_help = EXIT_HELP)]
    DroidRaw {
        /// An episode folder or a folder above many (e.g. droid_raw/1.0.1).
        input: PathBuf,
        #[command(flatten)]
        droid: DroidArgs,
        #[command(flatten)]
        common: Common,
    },
    /// DROID's LeRobot v3 port: a dataset folder (meta/info.json, meta/episodes/, data/, videos/ in AV1 or
    /// H.264), read by episode index.
    #[command(after_help = EXIT_HELP)]
    Lerobot {
        /// The dataset folder (the one holding meta/info.json).
        input: PathBuf,
        #[command(flatten)]
        droid: DroidArgs,
        /// Only these episode indices: comma-separated `N` or half-open `A..B` ranges (e.g. `0..500,812`)
        /// [default: every episode]. Episodes already in the memory are skipped either way.
        #[arg(long, value_parser = parse_episode_ranges)]
        episodes: Option<EpisodeRanges>,
        #[command(flatten)]
        common: Common,
    },
    /// HOI4D sequence folders (`ZY…/H*/C*/N*/S*/s*/T*/`), one sequence or a tree of them; masks from 2Dseg.
    #[command(after_help = EXIT_HELP)]
    Hoi4d {
        /// A sequence folder, or a folder above many.
        input: PathBuf,
        #[command(flatten)]
        hoi4d: Hoi4dArgs,
        #[command(flatten)]
        common: Common,
    },
    /// RAM's released memory pickles (`<task>_new.pkl`), one file or every one under a folder.
    #[command(after_help = EXIT_HELP)]
    RamPkl {
        /// A `*_new.pkl` file or a folder searched for them.
        input: PathBuf,
        #[command(flatten)]
        common: Common,
    },
    /// Time the pipeline on a generated DROID RLDS fixture (release build advised).
    Bench(raap_ingest_bench::BenchArgs),
}

/// `--episodes`: half-open ranges of episode indices.
#[derive(Clone, Debug)]
struct EpisodeRanges(Vec<std::ops::Range<u64>>);

fn parse_episode_ranges(s: &str) -> Result<EpisodeRanges, String> {
    let num = |t: &str| t.trim().parse::<u64>().map_err(|_| format!("`{t}` is not an episode index"));
    s.split(',')
        .map(|part| match part.split_once("..") {
            Some((a, b)) => {
                let (a, b) = (num(a)?, num(b)?);
                if a < b { Ok(a..b) } else { Err(format!("`{part}` is an empty range")) }
            }
            None => num(part).map(|n| n..n + 1),
        })
        .collect::<Result<_, _>>()
        .map(EpisodeRanges)
}

#[derive(Args, Clone)]
struct Hoi4dArgs {
    /// `definitions/` folder [default: found beside or above the `ZY…` folders].
    #[arg(long)]
    definitions: Option<PathBuf>,
    /// `camera_params/` folder [default: found beside or above the `ZY…` folders].
    #[arg(long)]
    camera_params: Option<PathBuf>,
    /// `Hand_pose/` folder [default: beside the `ZY…` folders, if present].
    #[arg(long)]
    hand_pose: Option<PathBuf>,
    /// Use the object mask's centroid for the trajectory even where hand keypoints exist.
    #[arg(long)]
    no_hand_pose: bool,
    /// Treat mask colours outside the category's labels as background instead of rejecting the frame.
    #[arg(long)]
    lenient_mask_colours: bool,
}

impl Hoi4dArgs {
    fn options(&self) -> raap_formats::hoi4d::Hoi4dOptions {
        raap_formats::hoi4d::Hoi4dOptions {
            definitions_dir: self.definitions.clone(),
            camera_params_dir: self.camera_params.clone(),
            hand_pose_dir: self.hand_pose.clone(),
            use_hand_pose: !self.no_hand_pose,
            lenient_mask_colours: self.lenient_mask_colours,
            ..Default::default()
        }
    }
}

#[derive(Args, Clone)]
struct Common {
    /// Memory folder: created when missing, added to when present (entries already there are skipped).
    #[arg(long)]
    out: PathBuf,
    /// Segmenter for frames without a dataset mask [default: the models config's, i.e. isnet].
    #[arg(long, value_enum)]
    segmenter: Option<SegmenterChoice>,
    /// Models config (TOML, see docs/MODELS.md); default: the offline models.
    #[arg(long)]
    models: Option<PathBuf>,
    /// Candidates segmented and embedded together.
    #[arg(long, default_value_t = 16)]
    batch: usize,
    /// Entries per Parquet part (each part is committed when full).
    #[arg(long, default_value_t = 512)]
    part_rows: usize,
    /// Also store each contact frame as PNG in the memory.
    #[arg(long)]
    full_frame: bool,
    /// Stop after this many episodes.
    #[arg(long)]
    limit: Option<usize>,
}

impl Common {
    /// Flag checks that need no input (so a usage error is reported as one, before any file is opened).
    fn check(&self) -> Result<()> {
        if self.batch == 0 || self.part_rows == 0 {
            return Err(UsageError("--batch and --part-rows must be at least 1".into()).into());
        }
        Ok(())
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum Camera {
    Ext1,
    Ext2,
}

#[derive(Clone, Copy, ValueEnum)]
enum Rotation {
    /// scipy from_euler("xyz"): extrinsic x, y, z (DROID's own code).
    EulerXyz,
    /// scipy from_rotvec: axis × angle.
    RotationVector,
}

#[derive(Args, Clone)]
struct DroidArgs {
    /// Exterior camera whose image and extrinsics are used.
    #[arg(long, value_enum, default_value = "ext1")]
    camera: Camera,
    /// Rotation convention of the 6-number extrinsics.
    #[arg(long, value_enum, default_value = "euler-xyz")]
    rotation: Rotation,
    /// Intrinsics JSON {fx, fy, cx, cy, width, height} (px), rescaled to the frame size; default (raw: after
    /// an episode's own intrinsics_<serial>.json): the ZED 2 1280x720 values (fx = fy = 733.37, cx = 625.26,
    /// cy = 361.92) rescaled.
    #[arg(long)]
    intrinsics: Option<PathBuf>,
    /// Contact = first step whose gripper passes open + FRACTION * (closed - open).
    #[arg(long, default_value_t = raap_formats::droid::extract::DEFAULT_CONTACT_FRACTION)]
    contact_fraction: f64,
    /// The frame the crop comes from: the episode's first frame (the object at rest, as a query sees it) or
    /// the contact frame (the gripper on the part, hiding the contact).
    #[arg(long, value_enum, default_value = "first")]
    crop_frame: CropFrameArg,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum CropFrameArg {
    Contact,
    First,
}

impl DroidArgs {
    fn options(&self) -> Result<DroidOptions> {
        let intrinsics = self.intrinsics.as_deref().map(load_intrinsics_json).transpose()?;
        if !(0.0..1.0).contains(&self.contact_fraction) || self.contact_fraction == 0.0 {
            return Err(UsageError(format!("--contact-fraction {} must be in (0, 1)", self.contact_fraction)).into());
        }
        Ok(DroidOptions {
            camera: match self.camera {
                Camera::Ext1 => ExteriorCamera::One,
                Camera::Ext2 => ExteriorCamera::Two,
            },
            rotation: match self.rotation {
                Rotation::EulerXyz => RotationConvention::EulerXyz,
                Rotation::RotationVector => RotationConvention::RotationVector,
            },
            intrinsics,
            contact_fraction: self.contact_fraction,
            crop_frame: match self.crop_frame {
                CropFrameArg::Contact => CropFrame::Contact,
                CropFrameArg::First => CropFrame::First,
            },
            ..DroidOptions::default()
        })
    }
}

/// Runs one source's candidates through the pipeline and reports; exit 1 when nothing usable came out.
fn run_source(
    source: &str,
    input: &Path,
    common: &Common,
    out: OutputArgs,
    candidates: impl Iterator<Item = Result<Candidate, EpisodeError>>,
) -> Result<()> {
    let models = load_models(common.models.as_deref(), common.segmenter).context("loading the models")?;
    let opts = IngestOptions {
        batch: common.batch,
        part_rows: common.part_rows,
        full_frame: common.full_frame,
        source_label: source.into(),
        input_label: input.display().to_string(),
        ..IngestOptions::default()
    };
    let limit = common.limit.unwrap_or(usize::MAX);
    let summary = ingest(candidates.take(limit), common.limit.map(|n| n as u64), &models, &common.out, &opts)?;
    emit(out, &summary, Summary::render)?;
    judge(&summary)
}

fn judge(s: &Summary) -> Result<()> {
    if s.episodes_read == 0 {
        anyhow::bail!("{}: no episodes in the input", s.input);
    }
    if s.entries_written == 0 && s.skipped_duplicates == 0 {
        anyhow::bail!("every one of {} episodes was rejected (see {}/rejects.jsonl)", s.episodes_read, s.memory);
    }
    Ok(())
}

fn main() -> ExitCode {
    run_main(|| {
        let cli = Cli::parse();
        match cli.cmd {
            Cmd::DroidRlds { input, droid, common } => {
                common.check()?;
                let opts = droid.options()?;
                let candidates = raap_formats::droid::rlds::read_candidates(&input, &opts)
                    .with_context(|| format!("opening DROID RLDS folder {}", input.display()))?;
                run_source("droid-rlds", &input, &common, cli.out, candidates)
            }
            Cmd::DroidRaw { input, droid, common } => {
                common.check()?;
                let opts = droid.options()?;
                let candidates = raap_formats::droid::raw::read_candidates(&input, &opts)
                    .with_context(|| format!("opening DROID raw folder {}", input.display()))?;
                run_source("droid-raw", &input, &common, cli.out, candidates)
            }
            Cmd::Lerobot { input, droid, episodes, common } => {
                common.check()?;
                let opts = droid.options()?;
                let dataset = raap_formats::lerobot::LerobotDataset::open(&input)
                    .with_context(|| format!("opening LeRobot dataset {}", input.display()))?;
                let selection = episodes.map(|r| dataset.indices_in(&r.0));
                let candidates = dataset.into_candidates(selection, &opts);
                run_source("lerobot", &input, &common, cli.out, candidates)
            }
            Cmd::Hoi4d { input, hoi4d, common } => {
                common.check()?;
                let candidates = raap_formats::hoi4d::read_candidates(&input, &hoi4d.options())
                    .with_context(|| format!("opening HOI4D folder {}", input.display()))?;
                run_source("hoi4d", &input, &common, cli.out, candidates)
            }
            Cmd::RamPkl { input, common } => {
                common.check()?;
                let candidates = raap_formats::ram_pkl::read_candidates(&input)
                    .with_context(|| format!("opening RAM pickles {}", input.display()))?;
                run_source("ram-pkl", &input, &common, cli.out, candidates)
            }
            Cmd::Bench(args) => raap_ingest_bench::run(args, cli.out),
        }
    })
}

mod raap_ingest_bench {
    use super::*;
    use raap_ingest::bench::{BenchConfig, BenchReport};

    #[derive(Args)]
    pub struct BenchArgs {
        /// Episodes in the generated fixture.
        #[arg(long, default_value_t = 200)]
        episodes: usize,
        /// Steps per episode (15 Hz).
        #[arg(long, default_value_t = 24)]
        steps: usize,
        #[arg(long, default_value_t = 16)]
        batch: usize,
        /// Segmenter for the run (saliency by default: ISNet takes seconds per frame; it is timed apart).
        #[arg(long, value_enum, default_value = "saliency")]
        segmenter: SegmenterChoice,
        /// Frames to time ISNet on separately (0 skips).
        #[arg(long, default_value_t = 3)]
        isnet_frames: usize,
        /// Keep the fixture and memory in this folder (default: a temporary folder, removed).
        #[arg(long)]
        dir: Option<PathBuf>,
    }

    pub fn run(a: BenchArgs, out: OutputArgs) -> Result<()> {
        if a.episodes == 0 || a.batch == 0 || a.steps < 6 {
            return Err(UsageError("--episodes and --batch must be at least 1, --steps at least 6".into()).into());
        }
        let cfg = BenchConfig {
            episodes: a.episodes,
            steps: a.steps,
            batch: a.batch,
            segmenter: a.segmenter,
            isnet_frames: a.isnet_frames,
            dir: a.dir,
        };
        let report = raap_ingest::bench::run(&cfg)?;
        emit(out, &report, BenchReport::render)
    }
}

#[cfg(test)]
mod tests {
    use super::parse_episode_ranges;

    #[test]
    fn episode_ranges() {
        assert_eq!(parse_episode_ranges("0..3,7").unwrap().0, [0..3, 7..8]);
        assert!(parse_episode_ranges("5..5").unwrap_err().contains("empty"));
        assert!(parse_episode_ranges("a..3").unwrap_err().contains("`a`"));
    }
}
