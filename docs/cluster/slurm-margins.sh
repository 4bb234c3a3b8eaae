#!/bin/bash
# A controller's margins as a Slurm job array: one dimension per array task (five in all).
# Each task ends with two real-time runs, so it takes a whole 2-core node to itself.
#
#   jid=$(sbatch --parsable docs/cluster/slurm-margins.sh)
#   sbatch --dependency=afterok:$jid docs/cluster/slurm-merge.sh margins
#
#SBATCH --job-name=maglev-margins
#SBATCH --array=0-4
#SBATCH --exclusive
#SBATCH --cpus-per-task=2
#SBATCH --time=00:20:00
#SBATCH --output=shards/margins-%a.log
set -euo pipefail
N=${SLURM_ARRAY_TASK_COUNT:-5}
I=${SLURM_ARRAY_TASK_ID:?run this under sbatch --array}
maglev-plant margins --model ems --vehicle mg2 --shard "$I/$N" --quiet --out "shards/margins-$I"
