#!/bin/bash
# tools/cluster/slurm_dataset.sh on a real single-node Slurm (Debian's slurm-wlm + munge, started
# by local_slurm.sh in a temporary folder), as docs/cluster.md describes it:
#  1. a shard that never runs: the merge still starts (afterany), exits 1 and names the scene;
#  2. a 2-shard dataset under a 1-minute time limit, where shard 0 is requeued by hand
#     (`scontrol requeue`) after its first scene and shard 1 runs into the time limit: it is
#     warned, stops early, requeues itself and completes; the merge then succeeds and every
#     scene folder is byte-identical to a local `tangle dataset` run of the same spec;
#  3. meanwhile, a task whose warning is disabled (SIGCONT) reaches its hard limit: it is
#     requeued from the limit's SIGTERM and resumes; cancelled then, it stays cancelled; and a
#     task with --max-requeues 0 is warned, stops, is not requeued and ends FAILED.
#   usage: slurm_test.sh SOURCE_DIR TANGLE_PROGRAM
# Exit 0 pass, 1 fail, 77 skipped (only when the Slurm or munge daemons cannot start here, and
# never under CI=true).
# Takes ~4-6 minutes, mostly Slurm's own delays: a requeued job waits 121 s before it may start.
set -uo pipefail
src=${1:?source dir}
tangle=${2:?tangle program}
recipe=$src/tools/cluster/slurm_dataset.sh
export PATH="$PATH:/usr/sbin:/sbin"  # slurmctld, slurmd, munged, mungekey live there

kSpec=paper_bin_1
kTimeLimitMin=1  # Slurm's smallest time limit
# Slurm checks time limits, and sends --signal warnings, in a pass every 30 s; with a lead of
# 40 s under a 1-minute limit a running task is warned at the first pass after it started.
# Shard 1 is submitted ~8 s before a pass, so its first run is warned a few seconds in (the
# scene in flight is finished); a requeued run starts ~121 s after the requeue, ~25 s before a
# pass. Shard 1 gets ~40 s of work: its first run is still busy at the first pass even when
# scenes run 5x faster than calibrated (the calibration runs beside the two tasks of step 0,
# the shards beside one: a 30 s shard ran in 6.8 s and finished unwarned once scenes took
# 0.14 s), and the ~80 s of its first four runs (3 requeues) leave a 2x margin the other way.
kWarnLeadS=40
kSubmitBeforePassS=8
kPassPeriodS=30
kShardWorkS=40
kMaxRequeues=3
kMinScenesPerShard=5
# The hard-limit task: far more work than one run under the limit (Slurm kills at the first
# 30 s pass after the limit, so at 60-90 s). 400 scenes were enough at ~0.2 s a scene; at
# 0.14 s (7 scenes/s) they finished in 57 s, before the limit. 10000 take ~20 min here and
# still several minutes on a machine 5x faster; the task is cancelled in its second run, so
# the larger count costs no time.
kLimitScenes=10000
kLimitDeadlineS=330
kMergeDeadlineS=900

start_s=$(date +%s)
work=$(mktemp -d "${TMPDIR:-/tmp}/tangle-slurm-test.XXXXXX")
failures=0
source "$src/tests/cluster/local_slurm.sh"
finish() {
  local_slurm_stop
  if [ "$failures" -eq 0 ]; then rm -rf "$work"; else echo "slurm_test: logs kept in $work"; fi
}
trap finish EXIT
trap 'exit 1' INT TERM HUP

fail() {
  echo "FAIL: $*"
  failures=$((failures + 1))
}

# One field of `scontrol show job`, e.g. job_field 12_1 JobState.
job_field() {
  scontrol show job -o "$1" 2>/dev/null | tr ' ' '\n' | sed -n "s/^$2=//p" | head -n 1
}

# Waits until job $1 has ended (up to $2 s); prints its final state.
wait_job_end() {
  local id=$1 deadline=$(($(date +%s) + $2)) state
  while :; do
    state=$(job_field "$id" JobState)
    case "$state" in
      COMPLETED | FAILED | CANCELLED | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY | BOOT_FAIL | DEADLINE)
        echo "$state"; return 0 ;;
    esac
    if [ "$(date +%s)" -ge "$deadline" ]; then echo "still-${state:-unknown}"; return 1; fi
    sleep 2
  done
}

# Runs the recipe's submit; sets array_id and merge_id from what it prints.
submit() {
  local out
  out=$(TANGLE=$tangle "$recipe" submit "$@") || { fail "submit $* failed"; return 1; }
  echo "$out" | sed 's/^/  /'
  array_id=$(echo "$out" | sed -n 's/^array job \([0-9]*\):.*/\1/p')
  merge_id=$(echo "$out" | sed -n 's/^merge job \([0-9]*\):.*/\1/p')
  [ -n "$array_id" ] && [ -n "$merge_id" ] || { fail "submit printed no array and merge job id"; return 1; }
}

completed_in() {  # completed_in MANIFEST: its "complete" count (0 if absent)
  sed -n 's/^ *"complete": *\([0-9]*\),*$/\1/p' "$1" 2>/dev/null | head -n 1 | grep . || echo 0
}

now_ms() { echo $(($(date +%s%N) / 1000000)); }

# Skips where Slurm cannot run; under CI (CI=true, root, tools/setup.sh done) that is a failure.
skip() {
  if [ "${CI:-}" = true ]; then
    echo "FAIL: $* (CI=true: .ci/run installs and can start them, so this must not skip)"
    exit 1
  fi
  echo "SKIP: $*"
  exit 77
}
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  skip "slurmctld or munged not found (tools/setup.sh installs Debian's slurm-wlm and munge)"
fi
export LOCAL_SLURM_CTLD_DEBUG=debug2
local_slurm_start "$work/cluster" || skip "the Slurm daemons could not be started here (see above)"
echo "slurm_test: single-node cluster up in $work/cluster ($(sinfo -h -o '%P %D %T'))"

echo "== 0. a task without the warning, left to reach its hard limit (checked at the end)"
limit_log=
if submit --outputs none --logs "$work/logs-limit" "$kSpec" "$kLimitScenes" "$work/limit" 1 -- \
    --time="$kTimeLimitMin" --signal=B:CONT@1 --cpus-per-task=1; then
  limit_task=${array_id}_0
  limit_log=$work/logs-limit/tangle-dataset-${array_id}_0.log
  limit_t0=$(date +%s)
fi
norequeue_log=
if submit --outputs none --max-requeues 0 --logs "$work/logs-norequeue" "$kSpec" "$kLimitScenes" \
    "$work/norequeue" 1 -- --time="$kTimeLimitMin" --signal=B:USR1@"$kWarnLeadS" --cpus-per-task=1; then
  norequeue_task=${array_id}_0
  norequeue_log=$work/logs-norequeue/tangle-dataset-${array_id}_0.log
fi

elapsed() { echo "$(($(date +%s) - start_s)) s in"; }
echo "== 1. a shard that never runs: the merge reports it ($(elapsed))"
if submit --outputs none --logs "$work/logs-missing" "$kSpec" 2 "$work/missing" 2 -- \
    --hold --time="$kTimeLimitMin" --cpus-per-task=1; then
  scancel "${array_id}_1"
  scontrol release "${array_id}_0"
  state=$(wait_job_end "$merge_id" 180) || fail "merge job $merge_id hung: $state after 180 s"
  log=$work/logs-missing/tangle-dataset-merge-$merge_id.log
  sed 's/^/  | /' "$log"
  [ "$state" = FAILED ] || fail "merge job with a missing shard ended $state, want FAILED"
  [ "$(job_field "$merge_id" ExitCode)" = "1:0" ] ||
    fail "merge job exit code $(job_field "$merge_id" ExitCode), want 1:0"
  grep -q "1 of 2 scenes complete" "$log" || fail "merge log does not count 1 of 2 scenes"
  grep -q "missing (rerun shard 1/2): 000001" "$log" ||
    fail "merge log does not name the missing scene 000001 and its shard 1/2"
fi

echo "== 2. time each scene here, to size the shards ($(elapsed))"
# Two single-thread runs side by side, as the two shards will run, 6 scenes each (process
# start-up spread over more scenes); twice, keeping the faster round (a round that met a burst
# of load elsewhere overstates the time a scene takes).
scene_ms=
for round in 1 2; do
  t0=$(now_ms)
  calibration_pids=()
  for k in 0 1; do
    "$tangle" dataset "$kSpec" --count 12 --shard "$k/2" --threads 1 --outputs none -q \
      -o "$work/calibrate-$round" >/dev/null &
    calibration_pids+=($!)
  done
  for p in "${calibration_pids[@]}"; do wait "$p" || fail "calibration run failed"; done
  ms=$((($(now_ms) - t0) / 6))
  [ -z "$scene_ms" ] || [ "$ms" -lt "$scene_ms" ] && scene_ms=$ms
done
per_shard=$(((kShardWorkS * 1000 + scene_ms - 1) / scene_ms))
[ "$per_shard" -ge "$kMinScenesPerShard" ] || per_shard=$kMinScenesPerShard
count=$((2 * per_shard))
echo "slurm_test: $scene_ms ms a scene on one thread: $count scenes, $per_shard a shard"

echo "== 3. 2 shards under a ${kTimeLimitMin}-minute limit: shard 0 requeued by hand," \
  "shard 1 times out ($(elapsed))"
ctld_log=$work/cluster/log/slurmctld.log
passes=$(grep -c "Testing job time limits" "$ctld_log")
for ((t = 0; t < 4 * (kPassPeriodS + 5); ++t)); do
  [ "$(grep -c "Testing job time limits" "$ctld_log")" -gt "$passes" ] && break
  sleep 0.25
done
sleep $((kPassPeriodS - kSubmitBeforePassS))
out=$work/slurm
logs=$work/logs
submit --outputs none --logs "$logs" --max-requeues "$kMaxRequeues" "$kSpec" "$count" "$out" 2 -- \
  --time="$kTimeLimitMin" --signal=B:USR1@"$kWarnLeadS" --cpus-per-task=1 || exit 1
scontrol update JobId="${array_id}_0" TimeLimit=10 || fail "could not lift shard 0's time limit"
log0=$logs/tangle-dataset-${array_id}_0.log
log1=$logs/tangle-dataset-${array_id}_1.log
for ((t = 0; t < 240; ++t)); do
  [ "$(completed_in "$out/manifest.shard-0-of-2.json")" -ge 1 ] && break
  sleep 0.25
done
echo "slurm_test: shard 0 has $(completed_in "$out/manifest.shard-0-of-2.json") complete" \
  "scene(s): scontrol requeue"
scontrol requeue "${array_id}_0" || fail "scontrol requeue ${array_id}_0 failed"

# The local reference run waits for shard 1's requeue, when both shards sit out Slurm's delay.
for ((t = 0; t < 600; ++t)); do
  grep -q "requeueing" "$log1" 2>/dev/null && break
  sleep 0.25
done
"$tangle" dataset "$kSpec" --count "$count" --threads 2 --outputs none -q -o "$work/local" \
  >"$work/local.out" 2>&1 &
local_pid=$!

state=$(wait_job_end "$merge_id" "$kMergeDeadlineS") ||
  fail "merge job $merge_id did not end within $kMergeDeadlineS s ($state)"
local_rc=0
wait "$local_pid" || local_rc=$?
for f in "$log0" "$log1" "$logs/tangle-dataset-merge-$merge_id.log"; do
  echo "-- $(basename "$f")"
  sed 's/^/  | /' "$f"
done
[ "$local_rc" -eq 0 ] || { fail "local reference run exited $local_rc"; cat "$work/local.out"; }

echo "== checks ($(elapsed))"
[ "$state" = COMPLETED ] || fail "merge job ended $state, want COMPLETED"
grep -q "$count of $count scenes complete" "$logs/tangle-dataset-merge-$merge_id.log" ||
  fail "merge log does not report $count of $count scenes complete"
[ -f "$out/manifest.json" ] || fail "no merged manifest.json"
for task in 0 1; do
  [ "$(job_field "${array_id}_$task" JobState)" = COMPLETED ] ||
    fail "shard $task ended $(job_field "${array_id}_$task" JobState), want COMPLETED"
  [ "$(job_field "${array_id}_$task" Restarts)" -ge 1 ] 2>/dev/null ||
    fail "shard $task was never requeued (Restarts=$(job_field "${array_id}_$task" Restarts))"
done
# Shard 0: Slurm's requeue, no requeue of its own, then a run that skips the finished scenes.
grep -q "DUE TO JOB REQUEUE" "$log0" || fail "shard 0's log does not show the manual requeue"
grep -q "run 2 on" "$log0" || fail "shard 0's log lacks its second run (--open-mode=append?)"
! grep -q "requeueing" "$log0" || fail "shard 0 requeued itself on top of the manual requeue"
grep -Eq "[1-9][0-9]* already complete" "$log0" || fail "shard 0's second run resumed nothing"
# Shard 1: warned before the limit, stopped cleanly (130), requeued itself, then finished.
grep -q "time limit near, stopping tangle" "$log1" || fail "shard 1 was never warned (USR1)"
grep -q "tangle exited 130" "$log1" || fail "shard 1's tangle did not stop with 130"
grep -q "requeueing (requeue 1 of at most $kMaxRequeues)" "$log1" || fail "shard 1 did not requeue itself"
! grep -q "DUE TO TIME LIMIT" "$log1" || fail "shard 1 was killed at the time limit, not stopped early"
grep "tangle exited" "$log1" | tail -n 1 | grep -q "tangle exited 0" ||
  fail "shard 1's last run did not finish (tangle exited 0)"
grep -Eq "[1-9][0-9]* already complete" "$log1" || fail "shard 1's later run resumed nothing"
# The hard-limit task: requeued from the limit's SIGTERM, resumed; a scancel is not requeued.
if [ -n "$limit_log" ]; then
  first_progress_after_rerun() {
    awk '/run 2 on/ {f = 1; next} f && /^dataset: [0-9]+\/[0-9]+ scenes/ {print; exit}' "$limit_log"
  }
  while [ -z "$(first_progress_after_rerun)" ] && [ $(($(date +%s) - limit_t0)) -lt "$kLimitDeadlineS" ]; do
    sleep 1
  done
  scancel "$limit_task"
  limit_state=$(wait_job_end "$limit_task" 60)
  echo "-- $(basename "$limit_log") (cancelled in its second run)"
  grep -v '^dataset: [0-9]' "$limit_log" | sed 's/^/  | /'
  grep -q "DUE TO TIME LIMIT" "$limit_log" || fail "the hard-limit task never reached its limit"
  grep -q "time limit reached" "$limit_log" || fail "the hard-limit task did not see Reason=TimeLimit"
  grep -q "requeueing (requeue 1 of at most 5)" "$limit_log" ||
    fail "the hard-limit task did not requeue itself"
  grep -m 1 "tangle exited" "$limit_log" | grep -q "tangle exited 130" ||
    fail "at the hard limit tangle did not finish its scene and exit 130"
  resumed_at=$(first_progress_after_rerun | sed -n 's/^dataset: \([0-9]*\)\/.*/\1/p')
  [ "${resumed_at:-0}" -ge 2 ] ||
    fail "the hard-limit task's second run did not resume (first line: $(first_progress_after_rerun))"
  [ "$limit_state" = CANCELLED ] || fail "the cancelled task ended $limit_state, want CANCELLED"
  [ "$(grep -c "requeueing" "$limit_log")" -eq 1 ] || fail "the cancelled task requeued itself"
  [ "$(job_field "$limit_task" Restarts)" = 1 ] ||
    fail "the cancelled task has Restarts=$(job_field "$limit_task" Restarts), want 1"
fi
# --max-requeues 0: warned, stopped, not requeued.
if [ -n "$norequeue_log" ]; then
  norequeue_state=$(wait_job_end "$norequeue_task" 60)
  echo "-- $(basename "$norequeue_log") (--max-requeues 0)"
  grep -v '^dataset: [0-9]' "$norequeue_log" | sed 's/^/  | /'
  grep -q "time limit near, stopping tangle" "$norequeue_log" ||
    fail "the --max-requeues 0 task was never warned"
  grep -q "not requeued: already requeued 0 time(s), --max-requeues 0" "$norequeue_log" ||
    fail "the --max-requeues 0 task does not say it is not requeued"
  ! grep -q "requeueing" "$norequeue_log" || fail "the --max-requeues 0 task requeued itself"
  [ "$norequeue_state" = FAILED ] && [ "$(job_field "$norequeue_task" ExitCode)" = "130:0" ] ||
    fail "the --max-requeues 0 task ended $norequeue_state" \
      "$(job_field "$norequeue_task" ExitCode), want FAILED 130:0"
fi
# The bytes: every scene folder as one machine makes it.
scenes_local=$(cd "$work/local" && ls -d [0-9][0-9][0-9][0-9][0-9][0-9] 2>/dev/null | wc -l)
scenes_slurm=$(cd "$out" && ls -d [0-9][0-9][0-9][0-9][0-9][0-9] 2>/dev/null | wc -l)
[ "$scenes_local" -eq "$count" ] && [ "$scenes_slurm" -eq "$count" ] ||
  fail "scene folders: $scenes_slurm from Slurm, $scenes_local local, want $count each"
files=0
for d in "$work/local"/[0-9][0-9][0-9][0-9][0-9][0-9]; do
  diff -r "$d" "$out/$(basename "$d")" >/dev/null || fail "scene $(basename "$d") differs from the local run"
  files=$((files + $(find "$d" -type f | wc -l)))
done
[ -z "$(find "$out" -maxdepth 1 -name '.*.partial.*')" ] || fail "partial scene folders left behind"
echo "slurm_test: $files files in $count scenes compared with the local run;" \
  "shard 1 ran $(grep -c "run [0-9]* on" "$log1") time(s); $(($(date +%s) - start_s)) s in all"
if [ "$failures" -gt 0 ]; then
  echo "slurm_test: $failures check(s) failed"
  exit 1
fi
echo "slurm_test: passed"
