#!/bin/bash
# The studies as a Slurm job array: one deterministic slice per array task, then one merge.
#
#   mkdir -p shards      # Slurm writes the tasks' logs there
#   jid=$(sbatch --parsable docs/cluster/slurm-studies.sh)
#   sbatch --dependency=afterok:$jid docs/cluster/slurm-merge.sh studies
#
# MAGLEV_STUDIES replaces the studies' own flags (default --model both), e.g.
# `MAGLEV_STUDIES=--quick sbatch --array=0-1 …` (tests/tests/slurm.rs does; not through
# --export, which splits its list at commas).
#
#SBATCH --job-name=maglev-studies
#SBATCH --array=0-7
#SBATCH --cpus-per-task=2
#SBATCH --time=00:30:00
#SBATCH --output=shards/studies-%a.log
set -euo pipefail
N=${SLURM_ARRAY_TASK_COUNT:-8}
I=${SLURM_ARRAY_TASK_ID:?run this under sbatch --array}
maglev-plant studies ${MAGLEV_STUDIES:---model both} --shard "$I/$N" --jobs "${SLURM_CPUS_PER_TASK:-2}" --quiet --out "shards/studies-$I"
