#!/usr/bin/env bash
# The scale benchmark (issue 23, docs/sim.md "The scale benchmark"): every task of raap-sim, N demonstrations per
# task in the DROID raw layout with ground truth (the memory), M held-out scenes per task (ground truth only,
# other seeds: unseen instances), ingested into one memory, indexed, and one alignment model per task family
# ("open …", "pick up …") trained into the memory's checkpoint registry.
#
#   scripts/benchmark.sh [OUT]        # default OUT: target/bench23
#
# Knobs (environment): RAAP_BENCH_EPISODES (150), RAAP_BENCH_HELDOUT (20), RAAP_BENCH_JOBS (2: one generator per
# core), RAAP_BENCH_DISTRACTORS (2 per scene), RAAP_BENCH_EPOCHS (15), RAAP_BIN (target/debug). The tasks are dealt round-robin to the jobs; each job
# generates its tasks and then ingests them, one ingest at a time (flock), so one half is ingested while the other
# is still generated. Prints the time of every phase; exits non-zero if any phase fails.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/bench23}
bin=${RAAP_BIN:-target/debug}
episodes=${RAAP_BENCH_EPISODES:-150}
heldout=${RAAP_BENCH_HELDOUT:-20}
jobs=${RAAP_BENCH_JOBS:-2}
epochs=${RAAP_BENCH_EPOCHS:-15}
distractors=${RAAP_BENCH_DISTRACTORS:-2}
mapfile -t tasks < <("$bin/raap-sim" tasks)
[ "${#tasks[@]}" -gt 0 ] || { echo "raap-sim tasks listed no task" >&2; exit 1; }
mkdir -p "$out"
t0=$(date +%s)
stamp() { echo "[$(( $(date +%s) - t0 )) s] $*"; }

job() {
  local j=$1 list=() i
  for i in "${!tasks[@]}"; do
    if [ $(( i % jobs )) -eq "$j" ]; then list+=("${tasks[$i]}"); fi
  done
  [ "${#list[@]}" -gt 0 ] || return 0
  local csv
  csv=$(IFS=,; echo "${list[*]}")
  stamp "job $j: generating $csv ($episodes demonstrations each)"
  "$bin/raap-sim" generate --tasks "$csv" --episodes "$episodes" --seed 1 --out "$out/sim_$j" --layout droid-raw,gt \
      --distractors "$distractors"
  "$bin/raap-sim" generate --tasks "$csv" --episodes "$heldout" --seed 9000 --out "$out/heldout_$j" --layout gt \
      --distractors "$distractors"
  stamp "job $j: generated; ingesting"
  flock "$out/.ingest.lock" "$bin/raap-ingest" droid-raw "$out/sim_$j/droid_raw" --out "$out/memory" --segmenter saliency
  stamp "job $j: ingested"
}

pids=()
for j in $(seq 0 $(( jobs - 1 ))); do
  job "$j" > "$out/job_$j.log" 2>&1 &
  pids+=($!)
done
failed=0
for j in "${!pids[@]}"; do
  if ! wait "${pids[$j]}"; then echo "job $j failed: see $out/job_$j.log" >&2; failed=1; fi
done
grep -h '^\[' "$out"/job_*.log || true
[ "$failed" -eq 0 ] || exit 1

"$bin/raap-index" build --memory "$out/memory"
stamp "indexed"
# One model per family, in the memory's registry; the families train side by side (one core each).
family() {
  local verb=$1 first="" merges=() t
  for t in "${tasks[@]}"; do
    case "$t" in
      "$verb"_*)
        local label
        label=$("$bin/raap-sim" tasks --instructions | awk -F'\t' -v id="$t" '$1 == id { print $2 }')
        if [ -z "$first" ]; then first=$label; else merges+=(--merge "$label"); fi ;;
    esac
  done
  [ -n "$first" ] || return 0
  "$bin/raap-train" --memory "$out/memory" --task "$first" "${merges[@]}" --all --epochs "$epochs" --json \
      > "$out/train_$verb.json"
}
family open & p1=$!
family pickup & p2=$!
wait "$p1" && wait "$p2"
stamp "trained; done: memory $out/memory, held-out scenes $out/heldout_*"
