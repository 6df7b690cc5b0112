//! `raap-query eval`: the engine on ground-truth scenes, every variant asked per scene.

use std::path::Path;

use anyhow::{Context, Result};
use raap_query::eval::pooling::Pooling;
use raap_query::eval::{Record, Scene, load_scenes, markdown, summaries};
use raap_query::{ContactMode, Engine, EngineOptions, Query, QueryOptions, Region};
use serde::Serialize;

/// Which object region the queries get.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
pub enum EvalRegion {
    /// The engine's segmenter (what an operator's query does).
    Segment,
    /// The scene's ground-truth object mask (the segmenter taken out of the measurement).
    GtMask,
}

#[derive(Serialize)]
pub struct Report {
    pub k: usize,
    pub region: EvalRegion,
    pub scenes: usize,
    pub summaries: std::collections::BTreeMap<String, Vec<(String, raap_query::eval::Summary)>>,
    pub records: Vec<Record>,
    /// The retrieval study (`--retrieval`): precision@K per global embedding.
    pub retrieval: Vec<raap_query::eval::retrieval::PoolingResult>,
    #[serde(skip)]
    pub markdown: String,
}

pub fn run(
    opts: &EngineOptions,
    scenes_dirs: &[std::path::PathBuf],
    contact: &[ContactMode],
    k: usize,
    region: EvalRegion,
    limit: Option<usize>,
    poolings: &[Pooling],
) -> Result<Report> {
    let mut scenes = Vec::new();
    for d in scenes_dirs {
        scenes.extend(load_scenes(d)?);
    }
    if let Some(n) = limit {
        scenes.truncate(n);
    }
    let engine = Engine::open(opts)?;
    anyhow::ensure!(k <= engine.max_k(), "-k {k}: the checkpoint's model takes at most {}", engine.max_k());
    let pb = raap_cli::bar((scenes.len() * contact.len()) as u64, "scenes");
    let mut records = Vec::new();
    // Each scene's image and region read once, for the variants and the retrieval study alike.
    let queries = scenes.iter().map(|s| Ok((s.clone(), query(s, k, region)?))).collect::<Result<Vec<_>>>()?;
    for (s, q) in &queries {
        for &mode in contact {
            let name = format!("{mode:?}").to_lowercase();
            match engine.query_opts(q, &QueryOptions { contact: mode, ..Default::default() }) {
                Ok((a, _)) => records.push(Record::new(s, &name, &a)),
                // One scene the engine cannot answer (no object found, say) does not stop the rest.
                Err(e) => tracing::warn!(scene = %s.id, variant = %name, "not answered: {e}"),
            }
            pb.inc(1);
        }
    }
    pb.finish_and_clear();
    let summaries = summaries(&records);
    let mut markdown = markdown(&summaries, k);
    let mut retrieval = Vec::new();
    if !poolings.is_empty() {
        let pb = raap_cli::bar((engine.entries().len() + queries.len()) as u64, "crops");
        retrieval = raap_query::eval::retrieval::study(&engine, &queries, poolings, k.max(1), || pb.inc(1))?;
        pb.finish_and_clear();
        markdown += "\n";
        markdown += &raap_query::eval::retrieval::markdown(&retrieval, k.max(1));
    }
    Ok(Report { k, region, scenes: scenes.len(), summaries, records, retrieval, markdown })
}

fn query(s: &Scene, k: usize, region: EvalRegion) -> Result<Query> {
    let image = raap_query::request::read_rgb(&s.image_path())?;
    let region = match region {
        EvalRegion::Segment => Region::Segment,
        EvalRegion::GtMask => Region::Mask(s.object_mask()?),
    };
    Ok(Query { image, task: s.instruction.clone(), k, region, depth: None })
}

/// Writes `eval.json` and `eval.md` into `out`.
pub fn write(r: &Report, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    std::fs::write(out.join("eval.json"), serde_json::to_vec_pretty(r)?)?;
    std::fs::write(out.join("eval.md"), &r.markdown)?;
    Ok(())
}
