#!/usr/bin/env bash
# make test-slurm: studies/slurm/job_array.sh on a real single-node SLURM
# (Debian 12's slurm-wlm 22.05 and munge), started here as root on localhost.
#
#   tests/slurm/test_slurm.sh BUILD_DIR
#
# Everything lives in a fresh temporary directory of its own: slurm.conf and
# cgroup.conf (the node's CPUs and memory read from this machine), a munge key,
# socket, state, spool, logs and pid files; free high ports, a cluster name of
# its own. No system-wide /etc/slurm, /etc/munge or running munged is used.
# munged, slurmctld and slurmd are started in the foreground in the
# background, so their PIDs are known; a trap stops each of them by PID (TERM,
# then KILL) on every exit path, then checks that none is left.
#
# The checks: the node comes up idle; the README's command (a 4-task array)
# runs and its merge job writes the merged file and report; the merged file
# equals an unsharded `slipbench run` of the same study bit for bit (timing
# aside, tests/slurm/compare_results.py); one task is requeued mid-run
# (`scontrol requeue`) and continues its shard (--resume), the merged file
# still equal; a failing merge and a failing task are reported (job FAILED,
# the message in its log; the merge job of a failed array cancelled); the
# cleanup leaves no daemon of ours alive, also on a failure path
# (a child run of this script that fails on purpose once the node is up).
# Then falsify and estimate over 2 worker steps (salloc, and
# studies/slurm/workers.sh under sbatch), a step killed mid-batch with
# scancel and a worker killed inside its step: each file equal to a
# single-process run's, no step or worker left (see that section below).
#
# Every wait has a deadline; on a failure the daemons' and jobs' logs are
# printed. KEEP=1 keeps the temporary directory.
set -euo pipefail
SRC=$(cd "$(dirname "$0")/../.." && pwd)
BUILD=$(cd "${1:?usage: test_slurm.sh BUILD_DIR [--fail-when-up PIDFILE]}" && pwd)
MODE=${2:-}
PY=/usr/bin/python3
RUNS=${SLURM_TEST_RUNS:-1200}   # the study's runs: each task takes seconds
# The parts to run (all by default; e.g. SLURM_TEST_PARTS=workers while
# working on one): "array" (the job array, and the cleanup on a failure
# path), "workers" (falsify and estimate over worker steps); "hold" (a
# debugging aid, not in the default) keeps the cluster up after the node is
# idle until $T/hold, which holds its SLURM_CONF, is removed.
PARTS=${SLURM_TEST_PARTS:-array workers}
START=$SECONDS
say() { echo "test-slurm: $*"; }

if [ "$(id -u)" -ne 0 ]; then
  echo "test-slurm: must run as root (it starts munged, slurmctld and slurmd; CI runs as root)" >&2
  exit 1
fi
for c in munged mungekey munge unmunge slurmctld slurmd sbatch squeue sinfo scontrol scancel; do
  command -v "$c" > /dev/null || { echo "test-slurm: $c not found (scripts/deps.sh slurm installs slurm-wlm and munge)" >&2; exit 1; }
done

T=$(mktemp -d /tmp/slipbench-slurm.XXXXXX)
mkdir -p "$T"/{munge,state,spool,log,run,work}
chmod 711 "$T" "$T/munge"  # munged wants its socket's directories searchable by all
PIDS=()     # the daemons started here, in start order
NAMES=()
CLUSTER=""

dump_logs() {
  for f in "$T"/log/* "$T"/work/*.log "$T"/work/results/*.log; do
    [ -f "$f" ] || continue
    echo "----- $f (last 40 lines)"
    tail -n 40 "$f"
  done
}

# Stops the daemons by PID, newest first: TERM, up to 10 s, then KILL. Then
# checks that none of them, and no process started from this directory (a
# job's slurmstepd or slipbench), is alive.
cleanup() {
  local rc=$? i pid left=()
  trap - EXIT INT TERM ERR
  set +e
  cd /
  # Jobs first (SLURM_CONF is ours once slurmctld was started).
  if [[ " ${NAMES[*]} " == *" slurmctld "* ]] && [ "${SLURM_CONF:-}" = "$T/slurm.conf" ]; then
    timeout 10 scancel --quiet --user=root > /dev/null 2>&1
  fi
  for ((i = ${#PIDS[@]} - 1; i >= 0; i--)); do
    pid=${PIDS[i]}
    kill -TERM "$pid" 2> /dev/null || continue
    for _ in $(seq 100); do kill -0 "$pid" 2> /dev/null || break; sleep 0.1; done
    if kill -0 "$pid" 2> /dev/null; then
      echo "test-slurm: ${NAMES[i]} ($pid) ignored TERM; KILL" >&2
      kill -KILL "$pid" 2> /dev/null
    fi
    wait "$pid" 2> /dev/null
  done
  for pid in "${PIDS[@]}"; do kill -0 "$pid" 2> /dev/null && left+=("$pid"); done
  # Anything else still running from the temporary directory: a job's
  # processes (their cwd or command line is under $T).
  for p in /proc/[0-9]*; do
    pid=${p#/proc/}
    [ "$pid" = $$ ] && continue
    if [[ "$(readlink "$p/cwd" 2> /dev/null)" == "$T"* ]] ||
      { tr '\0' ' ' < "$p/cmdline"; } 2> /dev/null | grep -qF "$T"; then
      [ "$pid" = "$BASHPID" ] || left+=("$pid")
    fi
  done
  if [ ${#left[@]} -gt 0 ]; then
    echo "test-slurm: processes still alive after the cleanup: ${left[*]}" >&2
    ps -o pid,ppid,args -p "$(IFS=,; echo "${left[*]}")" >&2
    kill -KILL "${left[@]}" 2> /dev/null
    rc=1
  elif [ ${#PIDS[@]} -gt 0 ]; then
    echo "test-slurm: stopped ${NAMES[*]} (pids ${PIDS[*]}); none is left"
  fi
  if [ "$rc" -ne 0 ] && [ "$MODE" != --fail-when-up ]; then
    dump_logs >&2
    echo "test-slurm: FAILED (exit $rc) after $((SECONDS - START)) s; files in $T" >&2
  elif [ "${KEEP:-0}" = 1 ]; then
    echo "test-slurm: files kept in $T"
  else
    rm -rf "$T"
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM
trap 'echo "test-slurm: line $LINENO: \`$BASH_COMMAND\` failed" >&2' ERR

fail() { echo "test-slurm: $*" >&2; exit 1; }

# waits until CMD succeeds, at most SECS seconds: wait_for SECS WHAT CMD...
wait_for() {
  local secs=$1 what=$2 t0=$SECONDS
  shift 2
  local i
  until "$@" > /dev/null 2>&1; do
    [ $((SECONDS - t0)) -lt "$secs" ] || fail "timed out after $secs s waiting for $what"
    for i in "${!PIDS[@]}"; do
      kill -0 "${PIDS[i]}" 2> /dev/null || fail "${NAMES[i]} (pid ${PIDS[i]}) exited while waiting for $what"
    done
    sleep 0.2
  done
}

start() { # start NAME CMD...: in the background, its PID recorded
  local name=$1
  shift
  "$@" > "$T/log/$name.out" 2>&1 &
  PIDS+=($!)
  NAMES+=("$name")
}

free_port() {
  "$PY" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

# --- munged, with a key, socket and files of its own
mungekey --create --keyfile="$T/munge/munge.key"
SOCK=$T/munge/munge.socket
start munged munged --foreground --key-file="$T/munge/munge.key" --socket="$SOCK" \
  --pid-file="$T/run/munged.pid" --log-file="$T/log/munged.log" --seed-file="$T/munge/munged.seed"
wait_for 20 "munged to answer on $SOCK" bash -c "munge -n -S '$SOCK' | unmunge -S '$SOCK'"

# --- slurm.conf for localhost
CPUS=$(nproc)
MEM_MB=$(($(awk '/^MemTotal:/ { print $2 }' /proc/meminfo) / 1024))
CTLD_PORT=$(free_port)
SLURMD_PORT=$(free_port)
while [ "$SLURMD_PORT" = "$CTLD_PORT" ]; do SLURMD_PORT=$(free_port); done
CLUSTER=sbtest$$
export SLURM_CONF=$T/slurm.conf
cat > "$SLURM_CONF" << EOF
# written by tests/slurm/test_slurm.sh
ClusterName=$CLUSTER
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$SOCK,cred_expire=10
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/run/slurmctld.pid
SlurmdPidFile=$T/run/slurmd.pid
SlurmctldLogFile=$T/log/slurmctld.log
SlurmdLogFile=$T/log/slurmd.log
PlugStackConfig=$T/plugstack.conf
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SlurmdParameters=config_overrides
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
SwitchType=switch/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
ReturnToService=2
MinJobAge=600
MailProg=/bin/true
KillWait=5
InactiveLimit=0
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=test Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
echo "IgnoreSystemd=yes" > "$T/cgroup.conf"
: > "$T/plugstack.conf"
say "slurm.conf in $T: node localhost with $CPUS CPUs and $MEM_MB MB, ports $CTLD_PORT/$SLURMD_PORT, cluster $CLUSTER"

start slurmctld slurmctld -D -c -i -f "$SLURM_CONF"
start slurmd slurmd -D -N localhost -f "$SLURM_CONF"
node_idle() { [ "$(timeout 10 sinfo -h -n localhost -o %t)" = idle ]; }
wait_for 60 "sinfo to show the node idle" node_idle
say "node idle after $((SECONDS - START)) s: $(sinfo -h -o '%P %a %D %t %c')"

if [ "$MODE" = --fail-when-up ]; then
  printf '%s\n' "${PIDS[@]}" > "${3:?}"
  fail "failing on purpose with the daemons up (the cleanup test)"
fi

if [[ " $PARTS " == *" array "* ]]; then
  # --- the cleanup on a failure path: a child run fails once its node is up;
  # its daemons must be gone when it exits.
  pidfile=$T/child.pids
  if KEEP=0 "$0" "$BUILD" --fail-when-up "$pidfile" > "$T/log/child.out" 2>&1; then
    fail "the child run meant to fail exited 0"
  fi
  [ -s "$pidfile" ] || { cat "$T/log/child.out" >&2; fail "the child run wrote no pids"; }
  while read -r pid; do
    if kill -0 "$pid" 2> /dev/null; then fail "daemon $pid of the failing child run is still alive"; fi
  done < "$pidfile"
  grep -q "none is left" "$T/log/child.out" || { cat "$T/log/child.out" >&2; fail "the child's cleanup did not confirm"; }
  say "cleanup on a failure path: the failing child run's daemons ($(tr '\n' ' ' < "$pidfile")) are gone"
fi

cd "$T/work"
ln -s "$BUILD" build
ln -s "$SRC/studies" studies
# a job (or every task of an array) has ended
UNFINISHED='JobState=(PENDING|RUNNING|COMPLETING|CONFIGURING|REQUEUED|REQUEUE_HOLD|REQUEUE_FED|SUSPENDED|RESIZING|SIGNALING|STAGE_OUT)'
finished() {
  local s
  s=$(timeout 10 scontrol show job "$1") || return 1
  ! grep -qE "$UNFINISHED" <<< "$s"
}
wait_gone() { wait_for "$1" "job $2 to finish" finished "$2"; }
job_state() { timeout 10 scontrol show job "$1" 2> /dev/null | grep -o 'JobState=[A-Z_]*' | head -1 | cut -d= -f2; }

# --- the job array, as README "Scale-out" says
if [[ " $PARTS " == *" array "* ]]; then
  cmd=(sbatch --array=0-3 studies/slurm/job_array.sh studies/custom_example.ini results/custom --runs "$RUNS")
  echo "\$ ${cmd[*]}"
  out=$(timeout 30 "${cmd[@]}")
  echo "$out"
  ARRAY=$(sed -n 's/^Submitted batch job \([0-9]*\)$/\1/p' <<< "$out")
  [ -n "$ARRAY" ] || fail "sbatch printed no job id"

  # Requeue one task mid-run: the first running task whose journal holds rows
  # (some 40 to 160 runs of its 300: a journal row is about 1.5 kB) and that
  # has not written its shard file.
  REQ=""
  t0=$SECONDS
  while [ -z "$REQ" ]; do
    [ $((SECONDS - t0)) -lt 90 ] || fail "no task of $ARRAY was caught mid-run within 90 s"
    for i in $(timeout 10 squeue -h -j "$ARRAY" -t R -o %K 2> /dev/null); do
      j=results/custom.shard$i.h5.journal
      if [ -f "$j" ] && [ "$(stat -c %s "$j")" -gt 60000 ] && [ "$(stat -c %s "$j")" -lt 250000 ] && [ ! -f "results/custom.shard$i.h5" ]; then
        REQ=$i
        break
      fi
    done
    sleep 0.1
  done
  echo "\$ scontrol requeue ${ARRAY}_$REQ"
  timeout 10 scontrol requeue "${ARRAY}_$REQ"
  wait_for 30 "task ${ARRAY}_$REQ to leave RUNNING" bash -c "[ \"\$(scontrol show job ${ARRAY}_$REQ | grep -o 'JobState=[A-Z_]*')\" != JobState=RUNNING ]"
  echo "\$ squeue"
  timeout 10 squeue

  wait_gone 150 "$ARRAY"
  MERGE=$(cat "results/custom.merge-of-$ARRAY" 2> /dev/null) || fail "task 0 wrote no merge marker"
  wait_gone 60 "$MERGE"
  for i in 0 1 2 3; do
    s=$(job_state "${ARRAY}_$i")
    [ "$s" = COMPLETED ] || fail "task ${ARRAY}_$i ended $s"
  done
  s=$(job_state "$MERGE")
  [ "$s" = COMPLETED ] || fail "merge job $MERGE ended $s: $(cat results/custom.merge.log)"
  echo "\$ ls results"
  ls results
  echo "\$ cat slipbench-${ARRAY}_$REQ.log"
  cat "slipbench-${ARRAY}_$REQ.log"
  if [ "$REQ" != 0 ]; then
    echo "\$ cat slipbench-${ARRAY}_0.log"
    cat "slipbench-${ARRAY}_0.log"
  fi
  echo "\$ cat results/custom.merge.log"
  cat results/custom.merge.log
  echo "\$ head -4 results/custom.report.txt"
  head -4 results/custom.report.txt

  # The requeued task started twice and its second start continued the shard.
  [ "$(grep -c "^job_array.sh: task $REQ of 4:" "slipbench-${ARRAY}_$REQ.log")" -ge 2 ] ||
    fail "task $REQ's log does not show two starts"
  grep -q "^job_array.sh: task $REQ: stopped by a signal, its finished runs kept" "slipbench-${ARRAY}_$REQ.log" ||
    fail "task $REQ's slipbench did not stop cleanly on the requeue's SIGTERM"
  resumed=$(sed -n 2p "results/custom.shard$REQ.report.txt")
  [[ "$resumed" =~ \(([0-9]+)\ now,\ ([0-9]+)\ from\ before\) ]] || fail "shard $REQ's report lacks 'N now, M from before': $resumed"
  timeout 10 scontrol show job "${ARRAY}_$REQ" | grep -q ' Restarts=1 ' || fail "SLURM does not count a restart of task $REQ"
  { [ "${BASH_REMATCH[1]}" -gt 0 ] && [ "${BASH_REMATCH[2]}" -gt 0 ]; } ||
    fail "the requeued task $REQ did not continue mid-run: $resumed"
  say "task $REQ was requeued mid-run and continued: $resumed"
  # Each task ran with the CPUs SLURM gave it (the default: 1 per task here).
  grep -q -- "--shard 1/4 --threads 1 on localhost" "slipbench-${ARRAY}_1.log" || fail "task 1 did not run 1 thread per allocated CPU"
  [ "$(grep -c 'submitted merge job' "slipbench-${ARRAY}_0.log")" -eq 1 ] || fail "task 0 did not submit exactly one merge job"
  grep -q "^slipbench merge: $RUNS runs from 4 files" results/custom.merge.log || fail "merge log lacks the merge line"

  # --- the merged file equals an unsharded run, bit for bit (timing aside)
  timeout 300 build/slipbench run studies/custom_example.ini --runs "$RUNS" --threads "$CPUS" --out unsharded.h5 --quiet > /dev/null ||
    [ $? -eq 1 ] || fail "the unsharded run failed"
  "$PY" "$SRC/tests/slurm/compare_results.py" results/custom.h5 unsharded.h5
  # ... and the comparison can fail: one bit of one field of one row flipped.
  cp unsharded.h5 flipped.h5
  "$PY" -c '
import sys, h5py, numpy as np
with h5py.File(sys.argv[1], "r+") as f:
    r = f["runs"][()]
    x = r["e_ult"].copy()
    x.view(np.uint64)[len(x) // 2] ^= np.uint64(1)
    r["e_ult"] = x
    f["runs"][...] = r' flipped.h5
  if "$PY" "$SRC/tests/slurm/compare_results.py" results/custom.h5 flipped.h5 > flipped.txt; then
    fail "compare_results.py did not see a flipped bit"
  fi
  grep -q "field e_ult differs in 1 rows" flipped.txt || fail "compare_results.py: $(cat flipped.txt)"

  # --- failures are reported. Two more arrays at once, SLIPBENCH a wrapper
  # that fails (exit 3, as an I/O failure does): one's merge, the other's
  # shard 1 (its merge job is then cancelled: the dependency cannot be met).
  cat > failing-slipbench << EOF
#!/bin/sh
case "\$1 \$*" in
  "merge "*) [ "\$FAIL" = merge ] && { echo "slipbench: merge: disk full (a stand-in failure)" >&2; exit 3; } ;;
  "run "*"--shard 1/2"*) [ "\$FAIL" = run ] && { echo "slipbench: run: disk full (a stand-in failure)" >&2; exit 3; } ;;
esac
exec "$BUILD/slipbench" "\$@"
EOF
  chmod +x failing-slipbench
  submit() { # submit FAIL PREFIX [SBATCH OPTIONS]: prints the array's job id
    local out fail=$1 prefix=$2
    shift 2
    out=$(FAIL=$fail SLIPBENCH=./failing-slipbench timeout 30 sbatch "$@" --array=0-1 studies/slurm/job_array.sh \
      studies/custom_example.ini "$prefix" --runs 8)
    sed -n 's/^Submitted batch job \([0-9]*\)$/\1/p' <<< "$out"
  }
  # (this one with the CPUs per task given: every CPU of the node)
  BAD=$(submit merge badmerge/custom --cpus-per-task="$CPUS")
  BADRUN=$(submit run badrun/custom)
  { [ -n "$BAD" ] && [ -n "$BADRUN" ]; } || fail "sbatch printed no job id"
  wait_gone 60 "$BAD"
  wait_gone 60 "$BADRUN"
  BADMERGE=$(cat "badmerge/custom.merge-of-$BAD" 2> /dev/null) || fail "array $BAD wrote no merge marker"
  CANCELLED=$(cat "badrun/custom.merge-of-$BADRUN" 2> /dev/null) || fail "array $BADRUN wrote no merge marker"
  wait_gone 60 "$BADMERGE"
  wait_gone 60 "$CANCELLED"
  s=$(job_state "$BADMERGE")
  [ "$s" = FAILED ] || fail "the failing merge job $BADMERGE ended $s, not FAILED"
  exitcode=$(timeout 10 scontrol show job "$BADMERGE" | grep -o ' ExitCode=[0-9:]*' | cut -d= -f2)
  [ "$exitcode" = 3:0 ] || fail "the failing merge job's ExitCode is $exitcode, not 3:0"
  grep -q "slipbench-merge: slipbench merge of the 2 shards into badmerge/custom.h5 failed (exit 3)" badmerge/custom.merge.log ||
    fail "the merge log does not say what failed: $(cat badmerge/custom.merge.log)"
  grep -q -- "--shard 1/2 --threads $CPUS on localhost" "slipbench-${BAD}_1.log" ||
    fail "sbatch --cpus-per-task=$CPUS did not give $CPUS threads: $(head -1 "slipbench-${BAD}_1.log")"
  say "a failing merge is reported: job $BADMERGE FAILED, ExitCode=$exitcode, log: $(grep slipbench-merge: badmerge/custom.merge.log)"
  s=$(job_state "${BADRUN}_1")
  [ "$s" = FAILED ] || fail "the failing task ${BADRUN}_1 ended $s, not FAILED"
  grep -q "^job_array.sh: task 1: slipbench run exited 3; the merge job will not run" "slipbench-${BADRUN}_1.log" ||
    fail "task ${BADRUN}_1's log does not say what failed: $(cat "slipbench-${BADRUN}_1.log")"
  s=$(job_state "$CANCELLED")
  [ "$s" = CANCELLED ] || fail "the merge job $CANCELLED of a failed array ended $s, not CANCELLED"
  [ ! -e badrun/custom.h5 ] || fail "a merged file was written from a failed array"
  say "a failing task is reported: ${BADRUN}_1 FAILED, log: $(grep 'task 1: slipbench run exited' "slipbench-${BADRUN}_1.log"); its merge job $CANCELLED $s"
fi

if [[ " $PARTS " == *" hold "* ]]; then
  echo "SLURM_CONF=$SLURM_CONF" > "$T/hold"
  while [ -e "$T/hold" ]; do sleep 1; done
fi

# --- falsify and estimate over SLURM worker steps (README "Scale-out",
# docs/INTERFACE.md 2.12), in allocations of 2 tasks of 1 CPU: the
# coordinator runs in the allocation (salloc runs it here; an sbatch script
# in the batch step), each worker is a job step of one task on a CPU of its
# own (srun -n1 -c1 --exclusive), its stdin and stdout forwarded by srun.
# Each file must equal a single-process run of the same command bit for bit
# (timing aside): with both steps running; after one step is killed
# mid-batch with `scancel --signal=KILL JOB.STEP` (its chunk computed again,
# the step started again); and after a worker dies mid-batch inside its
# step (SIGKILL after its 5th row: the tests' seam, which srun passes on in
# the environment). No step or worker may be left afterwards.
if [[ " $PARTS " == *" workers "* ]]; then
  WCMD="srun -n1 -c1 --exclusive build/slipbench worker --threads 1"
  FALSIFY=(falsify studies/falsify_example.ini --budget 60)
  FALSIFY_K=(falsify studies/falsify_example.ini --budget 240)
  ESTIMATE=(estimate studies/estimate_example.ini --event 'envelope_ratio > 0.85' --per-level 100)
  for ref in FALSIFY FALSIFY_K ESTIMATE; do
    declare -n args=$ref
    timeout 120 build/slipbench "${args[@]}" --out "$ref.single.h5" --quiet > "$ref.single.out" ||
      fail "the single-process ${args[*]} failed: $(cat "$ref.single.out")"
  done
  # a command as a shell line: an argument with a space or a quote in quotes
  shown() {
    local a out=""
    for a in "$@"; do
      if [[ "$a" =~ [[:space:]\'\"\>\<\$] ]]; then out+=" '$a'"; else out+=" $a"; fi
    done
    echo "${out# }"
  }
  granted() { sed -n 's/^salloc: Granted job allocation \([0-9]*\)$/\1/p' "$1"; }
  steps_of() { timeout 10 squeue -h -s -j "$1" -o %i 2> /dev/null | grep -E "^$1\.[0-9]+$"; }
  # slipbench workers still alive (their cwd is this directory)
  workers_alive() {
    local p
    for p in /proc/[0-9]*; do
      [ "$(readlink "$p/cwd" 2> /dev/null)" = "$T/work" ] || continue
      tr '\0' ' ' < "$p/cmdline" 2> /dev/null | grep -q 'slipbench worker' && echo "${p#/proc/}"
    done
    return 0
  }
  # after a job with worker steps: it COMPLETED, no step of it is left, no
  # worker process either
  after_job() {
    local s left
    wait_gone 30 "$1"
    s=$(job_state "$1")
    [ "$s" = COMPLETED ] || fail "job $1 ended $s"
    left=$(steps_of "$1" || true)
    [ -z "$left" ] || fail "steps of job $1 left: $left"
    left=$(workers_alive)
    [ -z "$left" ] || fail "worker processes left after job $1: $left"
  }

  # 1. falsify, the coordinator run by salloc
  echo "\$ $(shown salloc -n 2 -c 1 build/slipbench "${FALSIFY[@]}" --workers 2 --worker-cmd "$WCMD" --out falsify.workers.h5)"
  timeout 120 salloc -n 2 -c 1 build/slipbench "${FALSIFY[@]}" --workers 2 --worker-cmd "$WCMD" \
    --out falsify.workers.h5 > falsify.workers.out 2> falsify.workers.err ||
    { cat falsify.workers.out falsify.workers.err >&2; fail "falsify over 2 worker steps failed"; }
  cat falsify.workers.out falsify.workers.err
  JOB=$(granted falsify.workers.err)
  [ -n "$JOB" ] || fail "salloc said no job id"
  [ "$(grep -c "launch task StepId=$JOB\.[0-9]" "$T/log/slurmd.log")" -eq 2 ] ||
    fail "job $JOB did not run 2 worker steps: $(grep "StepId=$JOB\." "$T/log/slurmd.log")"
  after_job "$JOB"
  "$PY" "$SRC/tests/slurm/compare_results.py" falsify.workers.h5 FALSIFY.single.h5

  # 2. estimate, the coordinator an sbatch script's (studies/slurm/workers.sh)
  cmd=(sbatch --wait --ntasks=2 studies/slurm/workers.sh "${ESTIMATE[@]}" --out estimate.workers.h5)
  echo "\$ $(shown "${cmd[@]}")"
  out=$(timeout 120 "${cmd[@]}") || { cat slipbench-workers-*.log >&2; fail "sbatch --wait workers.sh estimate failed"; }
  echo "$out"
  JOB=$(sed -n 's/^Submitted batch job \([0-9]*\)$/\1/p' <<< "$out")
  echo "\$ cat slipbench-workers-$JOB.log"
  cat "slipbench-workers-$JOB.log"
  grep -q "^workers.sh: slipbench estimate with 2 worker steps (srun -n1 -c1 each)" "slipbench-workers-$JOB.log" ||
    fail "workers.sh did not start 2 worker steps"
  after_job "$JOB"
  "$PY" "$SRC/tests/slurm/compare_results.py" estimate.workers.h5 ESTIMATE.single.h5

  # 3. falsify, one worker step killed mid-batch by scancel: the first step
  # whose worker is computing (a thread running) once some rows are in.
  echo "\$ $(shown salloc -n 2 -c 1 build/slipbench "${FALSIFY_K[@]}" --workers 2 --worker-cmd "$WCMD" --out falsify.killed.h5) &"
  timeout 120 salloc -n 2 -c 1 build/slipbench "${FALSIFY_K[@]}" --workers 2 --worker-cmd "$WCMD" \
    --out falsify.killed.h5 > falsify.killed.out 2> falsify.killed.err &
  SPID=$!
  JOB="" KILLED=""
  t0=$SECONDS
  while [ -z "$KILLED" ]; do
    kill -0 "$SPID" 2> /dev/null || { cat falsify.killed.out falsify.killed.err >&2; fail "falsify ended before a step was killed"; }
    [ $((SECONDS - t0)) -lt 60 ] || fail "no worker step was caught computing within 60 s"
    [ -n "$JOB" ] || JOB=$(granted falsify.killed.err)
    if [ -n "$JOB" ] && [ "$(stat -c %s falsify.killed.h5.journal 2> /dev/null || echo 0)" -gt 20000 ]; then
      for step in $(steps_of "$JOB"); do
        for pid in $(timeout 10 scontrol listpids "$step" 2> /dev/null | awk '$1 ~ /^[0-9]+$/ { print $1 }'); do
          if tr '\0' ' ' < "/proc/$pid/cmdline" 2> /dev/null | grep -q 'slipbench worker' &&
            cat /proc/"$pid"/task/*/stat 2> /dev/null | awk '{ print $3 }' | grep -q R; then
            echo "\$ scancel --signal=KILL $step"
            timeout 10 scancel --signal=KILL "$step"
            KILLED=$step
            break 2
          fi
        done
      done
    fi
    sleep 0.02
  done
  status=0
  wait "$SPID" || status=$?
  cat falsify.killed.out falsify.killed.err
  [ "$status" -eq 0 ] || fail "falsify with a worker step killed exited $status"
  w=$(grep -E '^slipbench: warning: worker [12] was lost \(exited with status 137\) with runs [0-9]+\.\.[0-9]+ in flight; they were computed again$' falsify.killed.err) ||
    fail "the coordinator did not report the lost worker's chunk"
  grep -q "launch task StepId=$JOB\.2 " "$T/log/slurmd.log" || fail "no worker step was started again after $KILLED was killed"
  after_job "$JOB"
  "$PY" "$SRC/tests/slurm/compare_results.py" falsify.killed.h5 FALSIFY_K.single.h5
  say "step $KILLED killed mid-batch: ${w#slipbench: warning: }; step $JOB.2 started in its place"

  # 4. estimate, a worker killed inside its step after its 5th row
  echo "\$ SLIPBENCH_TEST_WORKER_DIE=5:died $(shown salloc -n 2 -c 1 build/slipbench "${ESTIMATE[@]}" --workers 2 --worker-cmd "$WCMD" --out estimate.died.h5)"
  SLIPBENCH_TEST_WORKER_DIE=5:$T/work/died timeout 120 salloc -n 2 -c 1 build/slipbench "${ESTIMATE[@]}" --workers 2 \
    --worker-cmd "$WCMD" --out estimate.died.h5 > estimate.died.out 2> estimate.died.err ||
    { cat estimate.died.out estimate.died.err >&2; fail "estimate with a worker dying failed"; }
  cat estimate.died.out estimate.died.err
  [ -e died ] || fail "no worker died (SLIPBENCH_TEST_WORKER_DIE did not reach a step?)"
  w=$(grep -E '^slipbench: warning: worker [12] was lost \(exited with status 137\) with runs [0-9]+\.\.[0-9]+ in flight; they were computed again$' estimate.died.err) ||
    fail "the coordinator did not report the lost worker's chunk"
  after_job "$(granted estimate.died.err)"
  "$PY" "$SRC/tests/slurm/compare_results.py" estimate.died.h5 ESTIMATE.single.h5
  say "a worker died mid-batch inside its step: ${w#slipbench: warning: }"
fi

say "passed in $((SECONDS - START)) s"
