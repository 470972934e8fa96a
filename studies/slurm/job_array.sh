#!/usr/bin/env bash
# A SLURM job array that runs one slipbench study across nodes. Array task I
# of N runs shard I/N (the runs with index % N == I) into PREFIX.shardI.h5,
# its report into PREFIX.shardI.report.txt. Task 0, when its shard is done,
# submits one merge job (a requeued task 0 does not submit a second) that
# waits for every task to succeed (afterok), joins the shards into PREFIX.h5
# (identical but for timing fields to an unsharded run) and writes its report
# to PREFIX.report.txt. See studies/slurm/README.md.
#
#   sbatch --array=0-3 studies/slurm/job_array.sh STUDY.ini OUT_PREFIX [RUN OPTIONS]
#
# RUN OPTIONS go to `slipbench run` (e.g. --runs 2000, --set study.seed=7).
# Submit from the directory that holds build/slipbench, or set SLIPBENCH.
#
# CPUs: the script requests none, so every task starts on any node: it gets
# the cluster's default (one CPU, or one core, per task) or what sbatch is
# told (--cpus-per-task=K; --exclusive for whole nodes), and runs one thread
# per CPU SLURM allocated to it on its node ($SLURM_CPUS_ON_NODE).
# SLIPBENCH_THREADS=T overrides the thread count.
#
# Failures: a task whose `slipbench run` fails (exit 2 or more; exit 1 only
# means runs not ok, which are recorded) fails with a message in its log, and
# the merge job is then cancelled by SLURM (--kill-on-invalid-dep). A failed
# merge or report exits non-zero (job state FAILED) and says what failed in
# PREFIX.merge.log. A requeued or preempted task continues its shard
# (--resume): only the runs in flight are recomputed.
#
#SBATCH --job-name=slipbench
#SBATCH --output=slipbench-%A_%a.log
#SBATCH --open-mode=append
set -euo pipefail
usage="usage: sbatch --array=0-(N-1) job_array.sh STUDY.ini OUT_PREFIX [slipbench run options]"
STUDY=${1:?$usage}
PREFIX=${2:?$usage}
shift 2
SLIPBENCH=${SLIPBENCH:-build/slipbench}
N=${SLURM_ARRAY_TASK_COUNT:?run as a job array: $usage}
I=${SLURM_ARRAY_TASK_ID:?run as a job array: $usage}
if [ "${SLURM_ARRAY_TASK_MIN:-0}" -ne 0 ] || [ "${SLURM_ARRAY_TASK_MAX:-$((N - 1))}" -ne $((N - 1)) ]; then
  echo "job_array.sh: the array must be 0-$((N - 1)) (one task per shard), not ${SLURM_ARRAY_TASK_MIN}-${SLURM_ARRAY_TASK_MAX}" >&2
  exit 2
fi
THREADS=${SLIPBENCH_THREADS:-${SLURM_CPUS_ON_NODE:-${SLURM_CPUS_PER_TASK:-1}}}
mkdir -p "$(dirname "$PREFIX")"
echo "job_array.sh: task $I of $N: slipbench run $STUDY --shard $I/$N --threads $THREADS on ${SLURMD_NODENAME:-$(hostname -s)}"
# A requeue, a preemption, the time limit or scancel sends SIGTERM to every
# process of the job, then SIGKILL after KillWait: slipbench stops cleanly on
# it with its finished runs written (exit 130), and the next start continues
# from them (--resume). This shell must only outlive it: slipbench runs in the
# background, and the shell catches the signal and waits.
"$SLIPBENCH" run "$STUDY" "$@" --shard "$I/$N" --threads "$THREADS" \
  --out "$PREFIX.shard$I.h5" --resume --quiet > "$PREFIX.shard$I.report.txt" &
pid=$!
trap ':' TERM INT
status=0
wait "$pid" || status=$?
while kill -0 "$pid" 2> /dev/null; do status=0; wait "$pid" || status=$?; done
trap - TERM INT
if [ "$status" -eq 130 ]; then
  echo "job_array.sh: task $I: stopped by a signal, its finished runs kept; a requeue continues the shard" >&2
  exit "$status"
elif [ "$status" -gt 1 ]; then
  echo "job_array.sh: task $I: slipbench run exited $status; the merge job will not run (see above; resubmit or requeue this task)" >&2
  exit "$status"
fi
sed -n 2p "$PREFIX.shard$I.report.txt"
[ "$I" -eq 0 ] || exit 0

# Task 0 submits the merge job, once per array: the marker file is created
# atomically (noclobber), so a requeued task 0 finds it and submits nothing.
marker="$PREFIX.merge-of-$SLURM_ARRAY_JOB_ID"
if ! (set -o noclobber; : > "$marker") 2> /dev/null; then
  echo "job_array.sh: merge job already submitted ($(cat "$marker"))"
  exit 0
fi
q() { printf '%q' "$1"; }
shards=""
for k in $(seq 0 $((N - 1))); do shards+=" $(q "$PREFIX.shard$k.h5")"; done
merge="$(q "$SLIPBENCH") merge --force $(q "$PREFIX.h5")$shards"
report="$(q "$SLIPBENCH") report $(q "$PREFIX.h5") > $(q "$PREFIX.report.txt")"
safe=${PREFIX//[^A-Za-z0-9._\/+-]/_}  # for the messages inside the job's command
# shellcheck disable=SC2016 # $? and $s are the merge job's, expanded there
fail() { printf '{ s=$?; echo "slipbench-merge: %s failed (exit $s)" >&2; exit $s; }' "$1"; }
wrap="$merge || $(fail "slipbench merge of the $N shards into $safe.h5");"
wrap+=" $report || $(fail "slipbench report of $safe.h5");"
wrap+=" echo \"slipbench-merge: wrote $safe.h5 and $safe.report.txt\""
if ! merge_id=$(sbatch --parsable --dependency=afterok:"$SLURM_ARRAY_JOB_ID" --kill-on-invalid-dep=yes \
  --job-name=slipbench-merge --output="$PREFIX.merge.log" --open-mode=append --wrap="$wrap"); then
  rm -f "$marker"
  echo "job_array.sh: task 0: submitting the merge job failed (sbatch above); merge by hand: $merge" >&2
  exit 1
fi
echo "$merge_id" > "$marker"
echo "job_array.sh: submitted merge job $merge_id (runs when every task of $SLURM_ARRAY_JOB_ID has succeeded)"
