#!/bin/bash
# Joins the shards of one job array (studies or margins) into what one unsharded run writes.
#SBATCH --job-name=maglev-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:05:00
set -euo pipefail
WHAT=${1:?studies or margins}
maglev-plant merge shards/"$WHAT"-*/ --out "results/$WHAT"
