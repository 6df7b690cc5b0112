#!/bin/bash
# Scale-out on SLURM: plan, one array task per shard, and a commit job that runs only if every shard succeeded.
#   deploy/slurm/submit.sh PIPELINE.toml SHARDS PLAN_DIR [sbatch options for the shard jobs...]
# PLAN_DIR must be a new folder on the filesystem every node sees (with the pipeline's sources and memory).
# A shard that failed: resubmit its index (`sbatch --array=3 --export=ALL,PLAN=... raap-shards.sbatch`), then
# the commit job; resubmitting every index is safe too (a shard with a receipt does nothing).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
pipeline=$1 shards=$2 dir=$3
shift 3
rc=0
summary=$(raap-pipeline plan "$pipeline" --shards "$shards" --out "$dir" --nothing-new-exit-code 99) || rc=$?
if [ "$rc" = 99 ]; then echo "nothing new: no job submitted" >&2; exit 0; fi
if [ "$rc" != 0 ]; then exit "$rc"; fi
n=$(printf '%s\n' "$summary" | tail -n 1 | python3 -c 'import json,sys; print(len(json.load(sys.stdin)["shards"]))')
plan="$dir/plan.json"
jid=$(sbatch --parsable --array=0-$((n - 1)) --export=ALL,PLAN="$plan" "$@" "$here/raap-shards.sbatch")
cid=$(sbatch --parsable --dependency=afterok:"$jid" --export=ALL,PLAN="$plan" "$here/raap-commit.sbatch")
echo "plan $plan: $n shards as array job $jid, commit job $cid (afterok)" >&2
echo "$jid $cid"
