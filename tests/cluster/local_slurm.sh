# A throw-away single-node Slurm cluster (Debian's slurm-wlm + munge) inside one folder, for the
# cluster tests: its own munge key and socket, slurm.conf, state, spool, logs and two free
# loopback ports, so it neither reads nor disturbs a system-wide Slurm or munge. Source this
# file, then
#   local_slurm_start DIR   # exports SLURM_CONF; returns 1 (reason on stderr) if the daemons
#                           # do not come up
#   local_slurm_stop        # cancels the cluster's jobs, stops its daemons by PID
# Everything the daemons and jobs write stays under DIR. LOCAL_SLURM_CTLD_DEBUG sets slurmctld's
# log level (default info; debug2 logs each 30 s pass over the time limits, which tests use to
# time their submissions). The main scheduler passes every 3 s (Slurm's default is 60 s), so a
# requeued job starts soon after it becomes eligible. The node offers 4 CPUs whatever the
# machine has (config_overrides), so a test can run 3 one-CPU tasks and a merge at once. Each
# daemon runs under `timeout` (LOCAL_SLURM_MAX_S, default 1800 s), so even a caller killed with
# SIGKILL leaves none behind.

local_slurm_dir=
local_slurm_pids=()

# Prints a TCP port in [base, base+500) that no socket uses (per /proc/net/tcp*), and that
# slurm.conf does not name yet.
local_slurm_free_port() {
  local base=$1 port hex
  for ((k = 0; k < 500; ++k)); do
    port=$((base + (k * 37 + $$) % 500))
    hex=$(printf '%04X' "$port")
    cat /proc/net/tcp /proc/net/tcp6 2>/dev/null | awk '{print $2}' | grep -qi ":$hex\$" && continue
    grep -q "Port=$port\$" "$local_slurm_dir/slurm.conf" 2>/dev/null && continue
    echo "$port"
    return 0
  done
  return 1
}

# Waits up to $2 seconds for the command in $3.. to succeed.
local_slurm_wait_for() {
  local what=$1 seconds=$2
  shift 2
  for ((t = 0; t < seconds * 4; ++t)); do
    "$@" >/dev/null 2>&1 && return 0
    sleep 0.25
  done
  echo "local_slurm: $what did not come up within ${seconds} s" >&2
  return 1
}

local_slurm_start() {
  mkdir -p "$1" && local_slurm_dir=$(cd "$1" && pwd) || local_slurm_dir=
  if [ -z "$local_slurm_dir" ] || [ "$local_slurm_dir" = / ]; then
    echo "local_slurm: cannot use '$1' as the cluster folder" >&2
    local_slurm_dir=
    return 1
  fi
  local d=$local_slurm_dir
  for tool in munged mungekey slurmctld slurmd sbatch scontrol squeue sinfo scancel timeout; do
    if ! command -v "$tool" >/dev/null; then
      echo "local_slurm: '$tool' not found (install Debian's slurm-wlm and munge)" >&2
      return 1
    fi
  done
  mkdir -p "$d/munge" "$d/state" "$d/spool" "$d/log"
  chmod 0700 "$d/munge"
  mungekey --create --keyfile="$d/munge/munge.key" --force >/dev/null 2>&1 ||
    { echo "local_slurm: mungekey could not write $d/munge/munge.key" >&2; return 1; }
  chmod 0600 "$d/munge/munge.key"
  local -a bounded=(timeout --kill-after=10 "${LOCAL_SLURM_MAX_S:-1800}")
  "${bounded[@]}" munged --foreground --force --socket="$d/munge/munge.socket" \
    --key-file="$d/munge/munge.key" \
    --pid-file="$d/munge/munged.pid" --log-file="$d/log/munged.log" \
    --seed-file="$d/munge/munged.seed" >>"$d/log/munged.out" 2>&1 &
  local_slurm_pids+=($!)
  local_slurm_wait_for munged 10 munge --socket="$d/munge/munge.socket" --string=ping || {
    tail -n 5 "$d/log/munged.log" "$d/log/munged.out" >&2 2>/dev/null; return 1; }

  local ctld_port slurmd_port host
  host=$(hostname -s)
  : >"$d/slurm.conf"
  ctld_port=$(local_slurm_free_port 26800) && echo "SlurmctldPort=$ctld_port" >>"$d/slurm.conf"
  slurmd_port=$(local_slurm_free_port 27400) && echo "SlurmdPort=$slurmd_port" >>"$d/slurm.conf"
  if [ -z "$ctld_port" ] || [ -z "$slurmd_port" ]; then
    echo "local_slurm: no free loopback port found" >&2
    return 1
  fi
  cat >>"$d/slurm.conf" <<CONF
ClusterName=tangle-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=$(id -un)
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$d/munge/munge.socket
StateSaveLocation=$d/state
SlurmdSpoolDir=$d/spool
SlurmctldPidFile=$d/slurmctld.pid
SlurmdPidFile=$d/slurmd.pid
SlurmctldLogFile=$d/log/slurmctld.log
SlurmdLogFile=$d/log/slurmd.log
SlurmctldDebug=${LOCAL_SLURM_CTLD_DEBUG:-info}
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
SchedulerParameters=sched_interval=3
MpiDefault=none
ReturnToService=2
MinJobAge=900
KillWait=30
SlurmdParameters=config_overrides
NodeName=tangle-node NodeHostname=$host NodeAddr=127.0.0.1 CPUs=4 RealMemory=4096 State=UNKNOWN
PartitionName=test Nodes=tangle-node Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF=$d/slurm.conf
  "${bounded[@]}" slurmctld -D -f "$SLURM_CONF" >>"$d/log/slurmctld.out" 2>&1 &
  local_slurm_pids+=($!)
  local_slurm_wait_for slurmctld 20 scontrol ping || {
    tail -n 5 "$d/log/slurmctld.log" "$d/log/slurmctld.out" >&2 2>/dev/null; return 1; }
  "${bounded[@]}" slurmd -D -N tangle-node -f "$SLURM_CONF" >>"$d/log/slurmd.out" 2>&1 &
  local_slurm_pids+=($!)
  local_slurm_wait_for slurmd 30 local_slurm_node_idle || {
    tail -n 5 "$d/log/slurmd.log" "$d/log/slurmd.out" >&2 2>/dev/null; return 1; }
}

local_slurm_node_idle() {
  sinfo -h -N -n tangle-node -o %T | grep -qx idle
}

local_slurm_stop() {
  [ -n "$local_slurm_dir" ] || return 0
  if [ -n "${SLURM_CONF:-}" ] && [ "${#local_slurm_pids[@]}" -ge 2 ]; then
    scancel --full --quiet --partition=test >/dev/null 2>&1 || true
    for ((t = 0; t < 60; ++t)); do
      [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break
      sleep 0.5
    done
  fi
  local pid
  for ((k = ${#local_slurm_pids[@]} - 1; k >= 0; --k)); do
    pid=${local_slurm_pids[k]}
    kill -TERM "$pid" 2>/dev/null || true  # timeout passes it on to the daemon
    for ((t = 0; t < 80; ++t)); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
    if kill -0 "$pid" 2>/dev/null; then
      local child
      for child in $(ps -o pid= --ppid "$pid" 2>/dev/null); do kill -KILL "$child" 2>/dev/null || true; done
      kill -KILL "$pid" 2>/dev/null || true
    fi
    wait "$pid" 2>/dev/null || true
  done
  # Job processes (slurmstepd and its children) detach from slurmd. Those of this cluster carry
  # its SLURM_CONF in their environment and are slurmstepd or have a SLURM_JOB_ID.
  local env_file vars
  for env_file in /proc/[0-9]*/environ; do
    pid=${env_file#/proc/}
    pid=${pid%/environ}
    vars=$({ tr '\0' '\n' <"$env_file"; } 2>/dev/null) || continue
    grep -qxF "SLURM_CONF=$local_slurm_dir/slurm.conf" <<<"$vars" || continue
    if grep -q '^SLURM_JOB_ID=' <<<"$vars" || [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = slurmstepd ]; then
      kill -KILL "$pid" 2>/dev/null || true
    fi
  done
  local_slurm_pids=()
  local_slurm_dir=
}
