#!/usr/bin/env bash
# A SLURM job array that runs one slipbench study across machines: each
# array task runs one shard (run i goes to shard i mod N), then a dependent
# job merges the shards into one file identical (but for timing fields) to an
# unsharded run. See studies/slurm/README.md.
#
#   sbatch --array=0-15 studies/slurm/job_array.sh studies/robustness.ini results/robustness
#   (then, once all tasks are done: the merge job below is submitted automatically)
#
#SBATCH --job-name=slipbench
#SBATCH --cpus-per-task=8
#SBATCH --time=02:00:00
#SBATCH --output=slipbench-%A_%a.log
set -euo pipefail
STUDY=${1:?usage: sbatch --array=0-(N-1) job_array.sh STUDY.ini OUT_PREFIX}
PREFIX=${2:?usage: sbatch --array=0-(N-1) job_array.sh STUDY.ini OUT_PREFIX}
SLIPBENCH=${SLIPBENCH:-build/slipbench}
N=${SLURM_ARRAY_TASK_COUNT:?run as a job array (sbatch --array=0-N)}
I=${SLURM_ARRAY_TASK_ID}
mkdir -p "$(dirname "$PREFIX")"
# --resume makes a requeued or preempted task continue where it stopped.
"$SLIPBENCH" run "$STUDY" --shard "$I/$N" --threads "${SLURM_CPUS_PER_TASK:-1}" \
  --out "$PREFIX.shard$I.h5" --resume --quiet > "$PREFIX.shard$I.report.txt" || [ $? -eq 1 ]
# The last task to start submits the merge, after the whole array succeeds.
if [ "$I" -eq 0 ]; then
  shards=$(for k in $(seq 0 $((N - 1))); do printf '%s ' "$PREFIX.shard$k.h5"; done)
  sbatch --dependency=afterok:"$SLURM_ARRAY_JOB_ID" --job-name=slipbench-merge \
    --wrap="$SLIPBENCH merge --force $PREFIX.h5 $shards && $SLIPBENCH report $PREFIX.h5 > $PREFIX.report.txt"
fi
