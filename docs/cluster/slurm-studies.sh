#!/bin/bash
# The studies as a Slurm job array: one deterministic slice per array task, then one merge.
#
#   jid=$(sbatch --parsable docs/cluster/slurm-studies.sh)
#   sbatch --dependency=afterok:$jid docs/cluster/slurm-merge.sh studies
#
#SBATCH --job-name=maglev-studies
#SBATCH --array=0-7
#SBATCH --cpus-per-task=2
#SBATCH --time=00:30:00
#SBATCH --output=shards/studies-%a.log
set -euo pipefail
N=${SLURM_ARRAY_TASK_COUNT:-8}
I=${SLURM_ARRAY_TASK_ID:?run this under sbatch --array}
maglev-plant studies --model both --shard "$I/$N" --jobs "${SLURM_CPUS_PER_TASK:-2}" --quiet --out "shards/studies-$I"
