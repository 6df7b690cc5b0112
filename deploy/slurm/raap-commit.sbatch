#!/bin/bash
# The plan's commit, after every array task succeeded (submit.sh: --dependency=afterok:<array job>).
#SBATCH --job-name=raap-commit
#SBATCH --cpus-per-task=2
#SBATCH --output=raap-commit-%j.log
set -euo pipefail
exec raap-pipeline commit --plan "$PLAN"
