#!/bin/bash
# A controller's margins as a Slurm job array: one dimension per array task (six in all).
# Each task ends with two real-time runs, so it takes a whole 2-core node to itself.
#
#   mkdir -p shards      # Slurm writes the tasks' logs there
#   jid=$(sbatch --parsable docs/cluster/slurm-margins.sh)
#   sbatch --dependency=afterok:$jid docs/cluster/slurm-merge.sh margins
#
# MAGLEV_MARGINS replaces the margins' own flags (default --model ems --vehicle mg2).
#
#SBATCH --job-name=maglev-margins
#SBATCH --array=0-5
#SBATCH --exclusive
#SBATCH --cpus-per-task=2
#SBATCH --time=00:20:00
#SBATCH --output=shards/margins-%a.log
set -euo pipefail
N=${SLURM_ARRAY_TASK_COUNT:-6}
I=${SLURM_ARRAY_TASK_ID:?run this under sbatch --array}
maglev-plant margins ${MAGLEV_MARGINS:---model ems --vehicle mg2} --shard "$I/$N" --quiet --out "shards/margins-$I"
