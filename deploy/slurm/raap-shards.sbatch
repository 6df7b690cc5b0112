#!/bin/bash
# One shard of a raap scale-out plan per array task (submitted by submit.sh with --array=0-(N-1), PLAN set).
#SBATCH --job-name=raap-shards
#SBATCH --cpus-per-task=2
#SBATCH --output=raap-shards-%A_%a.log
set -euo pipefail
exec raap-pipeline write-shard --plan "$PLAN" --shard "$SLURM_ARRAY_TASK_ID"
