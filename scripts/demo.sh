#!/usr/bin/env bash
# `make demo`: the main job end to end on data the project makes itself — the MuJoCo benchmark recorded in the
# DROID raw layout, ingested into a memory, indexed, a predictor trained, held-out scenes queried with
# pictures, the paper-style MAE table on the memory, success rates of executing the affordances in MuJoCo, and
# the memory published as a Lance dataset, and a scheduled incremental ingest run.
# Outputs in target/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${RAAP_BIN:-target/debug}
out=${RAAP_DEMO_OUT:-target/demo}
episodes=${RAAP_DEMO_EPISODES:-8}
rm -rf "$out"
mkdir -p "$out"
step() { printf '\n== %s\n' "$*"; }

step "1/10 models installed and verified"
"$bin/raap-models" check

step "2/10 simulation benchmark: $episodes demonstrations per task, DROID raw layout + ground truth"
"$bin/raap-sim" generate --tasks open_drawer,open_microwave,pickup_mug,pickup_bottle --episodes "$episodes" \
    --seed 1 --out "$out/sim" --layout droid-raw,gt --sheet
"$bin/raap-sim" generate --tasks open_drawer,open_cabinet,pickup_mug,pickup_kettle --episodes 1 \
    --seed 9000 --out "$out/heldout" --layout gt

step "3/10 ingest into an affordance memory (segmented crops, directions, DINOv2 + MiniLM embeddings)"
"$bin/raap-ingest" droid-raw "$out/sim/droid_raw" --out "$out/memory" --segmenter saliency

step "4/10 task-filtered index"
"$bin/raap-index" build --memory "$out/memory"

step "5/10 train the alignment model (K = 3): one on the open tasks (the default), one on the pick-ups; both in the memory's registry"
"$bin/raap-train" --memory "$out/memory" --task "open drawer" --merge "open microwave" --all --epochs 25 \
    --out "$out/memory/checkpoint"
"$bin/raap-train" --memory "$out/memory" --task "pick up mug" --merge "pick up bottle" --all --epochs 25 \
    --out "$out/memory/ckpt_pickup"

step "6/10 held-out scenes (unseen objects; open cabinet and kettle are unseen categories): query + overlay"
for gt in "$out"/heldout/gt/*/; do
  name=$(basename "$gt")
  task=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["instruction"])' "$gt/gt.json" 2>/dev/null \
         || echo "")
  [ -n "$task" ] || continue
  echo "-- $name: $task"
  "$bin/raap-query" --memory "$out/memory" --image "$gt/rgb_0000.png" --task "$task" --viz "$out/query_$name.png" || true
done

step "7/10 MAE table (paper layout: RAM-style baseline, RAAP K=0, K=3) on 1 split of the memory"
"$bin/raap-eval" tables --memory "$out/memory" --splits 1 --epochs 15 --out-dir "$out/eval"

step "8/10 execute in MuJoCo: new objects (seeds 9100+), RAAP vs the RAM-style baseline vs ground truth, success rates"
"$bin/raap-exec" eval --tasks open_drawer,open_microwave,pickup_mug,pickup_bottle --seed-start 9100 \
    --trials "${RAAP_DEMO_TRIALS:-1}" --methods raap,ram,gt --memory "$out/memory" --out "$out/exec"

step "9/10 a scheduled, incremental ingest run (docs/pipelines.md): only the episodes that landed since the last run"
# Night 1: two episodes land; the run ingests, indexes and publishes them. A second run finds nothing new.
"$bin/raap-sim" generate --tasks open_drawer --episodes 2 --seed 500 --out "$out/night1" --layout droid-raw
mkdir -p "$out/landing" && cp -r "$out/night1/droid_raw/." "$out/landing/"
printf 'memory = "nightly-memory"\ndataset = "nightly.lance"\nsegmenter = "saliency"\n\n[[sources]]\nkind = "droid-raw"\npath = "landing"\n' \
    > "$out/nightly.toml"
"$bin/raap-pipeline" run "$out/nightly.toml"
"$bin/raap-pipeline" run "$out/nightly.toml"
# Night 2: two more land; only they are read.
"$bin/raap-sim" generate --tasks open_drawer --episodes 2 --seed 600 --out "$out/night2" --layout droid-raw
cp -r "$out/night2/droid_raw/." "$out/landing/"
"$bin/raap-pipeline" run "$out/nightly.toml"

step "10/10 publish the memory as a Lance dataset (versions, indices) for analysts"
"$bin/raap-pipeline" publish --memory "$out/memory" --dataset "$out/raap.lance" --tag demo
"$bin/raap-pipeline" versions --dataset "$out/raap.lance"
py=${RAAP_ANALYST_PYTHON:-.raap/cache/venv-analysts/bin/python}
echo "open it from Python (docs/analysts.md):"
echo "  $py -c \"import lance; ds = lance.dataset('$(realpath "$out/raap.lance")'); print(ds.count_rows(), ds.schema.names)\""

echo
echo "demo outputs in $out/: sim/sheet.png, query_*.png, eval/results.md, eval/k_sweep.png, exec/table.md, exec/*/trial.png, exec/*/episode.mcap (open in Foxglove)"
