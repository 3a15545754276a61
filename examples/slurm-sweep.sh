#!/usr/bin/env bash
# A SLURM job array running one gelcollapse sweep in N slices, then merging them.
#
#   sbatch --array=0-7 examples/slurm-sweep.sh            # 8 slices of the grid below
#   sbatch --dependency=afterok:<jobid> --wrap "gelcollapse merge results/fig3/shard-*"
#
# Each task writes its own folder (results/fig3/shard-I); `gelcollapse merge` joins them into one
# sweep.csv identical to a single-machine run. Rerunning a task skips the cases it finished.
#SBATCH --job-name=gelcollapse-sweep
#SBATCH --cpus-per-task=4
#SBATCH --time=04:00:00
#SBATCH --output=results/fig3/slurm-%A_%a.log
set -euo pipefail

slices=${SLURM_ARRAY_TASK_COUNT:?run as a job array (sbatch --array=0-N)}
slice=${SLURM_ARRAY_TASK_ID:?run as a job array}

gelcollapse sweep \
  --phi0 0.05:0.55:11 --u 5,10,20,30,50 --cells 1000 --t-end 4 \
  --shard "${slice}/${slices}" --jobs "${SLURM_CPUS_PER_TASK:-1}" \
  --out "results/fig3/shard-${slice}"
