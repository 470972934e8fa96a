#!/usr/bin/env bash
# falsify or estimate in a SLURM allocation, one worker per task: the
# coordinator (this batch script's slipbench) runs on the first node and
# starts one job step per task, `srun -n1 -c K --exclusive slipbench worker`,
# each on K CPUs of its own (K: --cpus-per-task, default 1), its stdin and
# stdout forwarded by srun (docs/INTERFACE.md 2.12). The results file is the
# one a single process writes, bit for bit but for cpu_seconds and created.
#
#   sbatch --ntasks=W [--cpus-per-task=K] studies/slurm/workers.sh falsify|estimate STUDY.ini [OPTIONS]
#
# OPTIONS go to `slipbench falsify` or `estimate` (e.g. --budget 3000 --out
# F.h5; not --workers or --worker-cmd, which this script sets). Submit from
# the directory that holds build/slipbench, or set SLIPBENCH (the same build
# on every node).
#
# A worker step that is lost (its node, scancel of the step, a crash) loses
# only its chunk in flight, computed again by another worker, and is started
# again. --resume is passed, so a requeued or preempted job continues the
# search from its journal: SIGTERM reaches the coordinator, which writes the
# rows done (exit 130), and the next start continues identically.
#
#SBATCH --job-name=slipbench-workers
#SBATCH --output=slipbench-workers-%j.log
#SBATCH --open-mode=append
set -euo pipefail
usage="usage: sbatch --ntasks=W [--cpus-per-task=K] workers.sh falsify|estimate STUDY.ini [options]"
CMD=${1:?$usage}
case "$CMD" in
  falsify | estimate) ;;
  *) echo "workers.sh: $CMD: expected falsify or estimate; $usage" >&2; exit 2 ;;
esac
SLIPBENCH=${SLIPBENCH:-build/slipbench}
W=${SLURM_NTASKS:?run in a SLURM allocation: $usage}
K=${SLURM_CPUS_PER_TASK:-1}
echo "workers.sh: slipbench $CMD with $W worker steps (srun -n1 -c$K each), the coordinator on ${SLURMD_NODENAME:-$(hostname -s)}"
# --threads K: a worker's threads are its step's CPUs, also where SLURM does
# not bind a step to them (TaskPlugin=task/none). The coordinator is this
# process: SIGTERM (scancel, a requeue, the time limit) stops it cleanly.
exec "$SLIPBENCH" "$@" --resume --workers "$W" \
  --worker-cmd "srun -n1 -c$K --exclusive $(printf '%q' "$SLIPBENCH") worker --threads $K"
