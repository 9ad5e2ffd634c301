#!/bin/bash
# A tangle dataset on Slurm: one shard per array task on shared storage, then one merge job
# (DESIGN §11). docs/cluster.md describes the behaviour in full; in short:
#
#   tools/cluster/slurm_dataset.sh submit [--outputs LIST] [--logs DIR] [--max-requeues N] \
#       SPEC COUNT OUT_DIR SHARDS [-- SBATCH_OPTION...]
#
# submits an array of SHARDS tasks (task i runs `tangle dataset SPEC --count COUNT -o OUT_DIR
# --shard i/SHARDS --outputs LIST`, byte-identical to what one machine makes) and a merge job
# that starts once every task has ended, however it ended (afterany): it writes
# OUT_DIR/manifest.json and exits 0, or exits 1 naming the scenes still missing and their
# shards. It prints both job ids. Logs go to --logs DIR (default OUT_DIR/slurm-logs), appended across requeues.
# SBATCH_OPTIONs after `--` go to the array's sbatch (e.g. --partition, --time, --account).
#
# A task is warned with SIGUSR1 120 s before its time limit; it then stops tangle with SIGTERM
# (the scenes in flight are finished, tangle exits 130) and requeues itself, at most
# --max-requeues times (default 5); the requeued task skips its complete scenes. A task that
# reaches the limit anyway is requeued from its SIGTERM as well. A task cancelled, requeued by
# hand (`scontrol requeue`) or preempted is left to Slurm. Set TANGLE=/path/to/tangle if tangle
# is not on PATH.
#SBATCH --job-name=tangle-dataset
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=04:00:00
#SBATCH --requeue
#SBATCH --signal=B:USR1@120
#SBATCH --open-mode=append
#SBATCH --output=tangle-dataset-%A_%a.log
set -euo pipefail
TANGLE=${TANGLE:-tangle}
kDefaultMaxRequeues=5

die() {  # usage errors: one line, exit 2, nothing submitted
  echo "slurm_dataset.sh: $*" >&2
  exit 2
}

is_count() { [[ $1 =~ ^[0-9]+$ ]] && [ "$((10#$1))" -ge "$2" ]; }

submit() {
  local outputs=all logs= max_requeues=$kDefaultMaxRequeues
  while [ $# -gt 0 ]; do
    case "$1" in
      --outputs) [ $# -ge 2 ] || die "--outputs needs a value"; outputs=$2; shift 2 ;;
      --logs) [ $# -ge 2 ] || die "--logs needs a folder"; logs=$2; shift 2 ;;
      --max-requeues) [ $# -ge 2 ] || die "--max-requeues needs a number"; max_requeues=$2; shift 2 ;;
      --) break ;;
      -*) die "unknown option '$1' (see the header of $0)" ;;
      *) break ;;
    esac
  done
  [ $# -ge 4 ] || die "usage: $0 submit [--outputs LIST] [--logs DIR] [--max-requeues N]" \
    "SPEC COUNT OUT_DIR SHARDS [-- SBATCH_OPTION...]"
  local spec=$1 count=$2 out=$3 shards=$4
  shift 4
  if [ $# -gt 0 ]; then
    [ "$1" = "--" ] || die "unexpected argument '$1' after SHARDS (sbatch options go after --)"
    shift
  fi
  is_count "$count" 1 || die "COUNT '$count' must be an integer >= 1"
  is_count "$shards" 1 || die "SHARDS '$shards' must be an integer >= 1"
  is_count "$max_requeues" 0 || die "--max-requeues '$max_requeues' must be an integer >= 0"
  count=$((10#$count)); shards=$((10#$shards)); max_requeues=$((10#$max_requeues))
  [ "$shards" -le "$count" ] || die "SHARDS $shards is more than COUNT $count (a task would have no scene)"
  command -v sbatch >/dev/null || die "sbatch not found: submit from a Slurm login node"
  local tangle_bin
  tangle_bin=$(command -v "$TANGLE") || die "tangle program '$TANGLE' not found (set TANGLE=/path/to/tangle)"
  case "$tangle_bin" in /*) ;; *) tangle_bin="$PWD/$tangle_bin" ;; esac
  if [ -f "$spec" ]; then spec=$(cd "$(dirname "$spec")" && pwd)/$(basename "$spec"); fi
  mkdir -p "$out" || die "OUT_DIR '$out': cannot create it"
  out=$(cd "$out" && pwd)
  logs=${logs:-$out/slurm-logs}
  mkdir -p "$logs" || die "--logs '$logs': cannot create it"
  logs=$(cd "$logs" && pwd)

  local array_id merge_id
  array_id=$(TANGLE=$tangle_bin sbatch --parsable --array=0-$((shards - 1)) \
    --output="$logs/tangle-dataset-%A_%a.log" "$@" \
    "$0" "$spec" "$count" "$out" "$outputs" "$max_requeues") ||
    { echo "slurm_dataset.sh: sbatch refused the array (above); nothing submitted" >&2; exit 1; }
  array_id=${array_id%%;*}
  merge_id=$(TANGLE=$tangle_bin sbatch --parsable --job-name=tangle-dataset-merge \
    --dependency=afterany:"$array_id" --kill-on-invalid-dep=yes --cpus-per-task=1 --mem=1G \
    --time=00:30:00 --no-requeue --output="$logs/tangle-dataset-merge-%j.log" \
    "$0" merge "$out") || {
    echo "slurm_dataset.sh: array job $array_id is submitted but sbatch refused the merge job" \
      "(above); run '$tangle_bin dataset merge $out' once the array has ended" >&2
    exit 1
  }
  merge_id=${merge_id%%;*}
  echo "array job $array_id: $shards task(s), logs $logs/tangle-dataset-${array_id}_<task>.log"
  echo "merge job $merge_id: after every task has ended, log $logs/tangle-dataset-merge-$merge_id.log"
}

merge() {
  local out=${1:?usage: $0 merge OUT_DIR}
  echo "slurm_dataset: merge of $out (job ${SLURM_JOB_ID:-none}), $(date -u +%FT%TZ)"
  exec "$TANGLE" dataset merge "$out"
}

# One array task. Exit status: tangle's (0 done, 1 a scene failed, 2 bad input, 130 stopped
# and not requeued); a task it requeued is ended by Slurm itself.
task() {
  local spec=${1:?usage: sbatch --array=0-N $0 SPEC COUNT OUT_DIR [OUTPUTS [MAX_REQUEUES]]}
  local count=${2:?count} out=${3:?out dir} outputs=${4:-all} max_requeues=${5:-$kDefaultMaxRequeues}
  [ -n "${SLURM_ARRAY_TASK_ID:-}" ] ||
    die "run it as an array job (sbatch --array=0-N $0 ...) or with 'submit'"
  local shards=${SLURM_ARRAY_TASK_COUNT:-$((SLURM_ARRAY_TASK_MAX + 1))}
  local shard="${SLURM_ARRAY_TASK_ID}/${shards}" restarts=${SLURM_RESTART_COUNT:-0}
  # This task, not the whole array: the first task's SLURM_JOB_ID is also the array's id.
  task_ref="${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
  warned=0 early=0 requeued=0 pid=
  # The warning (--signal=B:USR1@...) reaches this shell only: pass it on as one SIGTERM, which
  # tangle answers by finishing the scenes in flight (a second one would abort them). A warning
  # that comes before tangle is started is passed on right after.
  trap 'warned=1; echo "slurm_dataset: time limit near, stopping tangle ($(date -u +%T))";
        if [ -n "$pid" ]; then kill -TERM "$pid" 2>/dev/null || true; else early=1; fi' USR1
  # SIGTERM comes from Slurm to every process of the job (tangle too) on scancel, requeue,
  # preemption or the time limit itself; only the last is ours to requeue.
  trap 'if [ "$requeued" = 0 ] && scontrol show job "$task_ref" 2>/dev/null |
          grep -q "Reason=TimeLimit"; then
          echo "slurm_dataset: time limit reached ($(date -u +%T))"; requeue_self; fi' TERM
  echo "slurm_dataset: shard $shard, job $task_ref ($SLURM_JOB_ID), run $((restarts + 1)) on $(hostname)," \
    "$(date -u +%FT%TZ)"
  "$TANGLE" dataset "$spec" --count "$count" -o "$out" --shard "$shard" \
    --threads "${SLURM_CPUS_PER_TASK:-2}" --outputs "$outputs" &
  pid=$!
  if [ "$early" = 1 ]; then kill -TERM "$pid" 2>/dev/null || true; fi
  # wait returns early for each trapped signal; tangle's own status comes once it is gone.
  while kill -0 "$pid" 2>/dev/null; do wait "$pid" || true; done
  local rc=0
  wait "$pid" || rc=$?
  echo "slurm_dataset: tangle exited $rc ($(date -u +%T))"
  # 130: stopped after the scenes in flight; 143: the signal came before tangle could catch it.
  if { [ "$rc" -eq 130 ] || [ "$rc" -eq 143 ]; } && [ "$warned" = 1 ] && [ "$requeued" = 0 ]; then
    requeue_self
  fi
  return "$rc"
}

requeue_self() {
  if [ "$restarts" -ge "$max_requeues" ]; then
    echo "slurm_dataset: not requeued: already requeued $restarts time(s), --max-requeues" \
      "$max_requeues; rerun the shard or resubmit to finish it" >&2
    return 0
  fi
  requeued=1
  echo "slurm_dataset: requeueing (requeue $((restarts + 1)) of at most $max_requeues)"
  # Slurm answers a requeue with SIGTERM to the whole job, scontrol included (status 143).
  local st=0
  scontrol requeue "$task_ref" || st=$?
  if [ "$st" -ne 0 ] && [ "$st" -ne 143 ]; then
    requeued=0
    echo "slurm_dataset: scontrol requeue $task_ref failed ($st); rerun the shard" >&2
  fi
}

case "${1:-}" in
  submit) shift; submit "$@" ;;
  merge) shift; merge "$@" ;;
  *) task "$@" ;;
esac
