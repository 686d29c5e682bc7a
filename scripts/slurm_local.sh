#!/usr/bin/env bash
# A real single-node Slurm cluster on this machine: for the batch runner's Slurm test
# (tests/batch/slurm_test.sh) and for trying `facetween batch` as an sbatch array (docs/BATCH.md).
#
#   scripts/slurm_local.sh start  [STATE_DIR]   start munged (if none runs), slurmctld and slurmd
#   scripts/slurm_local.sh stop   [STATE_DIR]   cancel its jobs, stop slurmd and slurmctld (and
#                                               munged, if this script started it and no other
#                                               Slurm daemon runs)
#   scripts/slurm_local.sh status [STATE_DIR]   what runs; exit 0 running, 3 not running
#   scripts/slurm_local.sh env    [STATE_DIR]   prints `export SLURM_CONF=...`, for
#                                               eval "$(scripts/slurm_local.sh env)"
#
# STATE_DIR (default ${FACETWEEN_SLURM_DIR:-/tmp/facetween-slurm}) holds everything of the
# cluster: slurm.conf (written by `start`), the controller's state, the node's spool, pid files
# and the logs (STATE_DIR/log). A Slurm configuration in /etc/slurm is neither read nor changed;
# sbatch, squeue, sinfo and scancel reach this cluster with SLURM_CONF=STATE_DIR/slurm.conf.
#
# One node, named `hostname -s`, at 127.0.0.1, with the CPUs nproc counts and a little under the
# machine's memory; one partition, `debug`, the default. Needs root (SlurmUser=root: jobs run as
# the user who submits them, here root) and Debian's packages slurm-wlm and munge. Environment:
#   FACETWEEN_SLURM_DIR   default STATE_DIR
#   FACETWEEN_SLURM_PORT  the controller's port (default 16817; the node's is one more), apart
#                         from Slurm's usual 6817/6818 so that a system cluster is not disturbed
#   FACETWEEN_SLURM_TIMEOUT  seconds `start` waits for the node to be idle (default 30)
#
# `start` is idempotent (a running cluster is left as it is) and on failure prints one error
# line and the tail of the daemons' logs, exit 1. `stop` leaves nothing of the cluster running.
set -euo pipefail

prog=slurm_local.sh
usage() { awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; }

cmd="${1:-}"
case "$cmd" in
  start|stop|status|env) ;;
  -h|--help|help) usage; exit 0 ;;
  *) echo "$prog: usage: $prog start|stop|status|env [STATE_DIR] (see --help)" >&2; exit 2 ;;
esac
(($# <= 2)) || { echo "$prog: too many arguments (see --help)" >&2; exit 2; }
state_arg="${2:-${FACETWEEN_SLURM_DIR:-/tmp/facetween-slurm}}"
port="${FACETWEEN_SLURM_PORT:-16817}"
timeout="${FACETWEEN_SLURM_TIMEOUT:-30}"
if ! [[ "$port" =~ ^[0-9]+$ ]] || ((port < 1024 || port > 65534)); then
  echo "$prog: FACETWEEN_SLURM_PORT must be a port number, 1024 to 65534" >&2
  exit 2
fi
[[ "$timeout" =~ ^[0-9]+$ ]] ||
  { echo "$prog: FACETWEEN_SLURM_TIMEOUT must be a number of seconds" >&2; exit 2; }

say() { printf '%s: %s\n' "$prog" "$*" >&2; }
err() { printf '%s: error: %s\n' "$prog" "$*" >&2; }

# An absolute STATE_DIR (created by start; the others only read it).
if [ "$cmd" = start ]; then
  mkdir -p "$state_arg"
fi
if [ -d "$state_arg" ]; then
  state=$(cd "$state_arg" && pwd)
else
  case "$state_arg" in /*) state="$state_arg" ;; *) state="$PWD/$state_arg" ;; esac
fi
conf="$state/slurm.conf"
logs="$state/log"
node=$(hostname -s)
munge_socket=/run/munge/munge.socket.2
# Written when this script starts munged (by any STATE_DIR): then the last `stop` stops it.
munge_marker=/run/munge/facetween-slurm-local.pid

if [ "$cmd" = env ]; then
  printf 'export SLURM_CONF=%q\n' "$conf"
  exit 0
fi

export SLURM_CONF="$conf"

# alive PID: the process exists and is not a zombie (an init that is slow to reap them keeps
# killed daemons listed).
alive() {
  local st
  kill -0 "$1" 2>/dev/null || return 1
  st=$(sed -n 's/^[0-9]* (.*) \([A-Z]\).*/\1/p' "/proc/$1/stat" 2>/dev/null || true)
  [ "$st" != Z ] && [ "$st" != X ]
}

# pid_of NAME: the pid in STATE_DIR/NAME.pid (or the file NAME) if that process is alive.
pid_of() {
  local f="$state/$1.pid" pid
  case "$1" in /*) f=$1 ;; esac
  [ -s "$f" ] || return 1
  pid=$(head -n1 "$f")
  [[ "$pid" =~ ^[0-9]+$ ]] && alive "$pid" || return 1
  echo "$pid"
}

munge_works() { command -v munge >/dev/null && munge -n </dev/null 2>/dev/null | unmunge >/dev/null 2>&1; }

show_logs() {  # show_logs FILE...: the last lines of those that are not empty
  local f
  for f in "$@"; do
    [ -s "$f" ] || continue
    printf -- '--- tail of %s\n' "$f" >&2
    tail -n 12 "$f" >&2
  done
}

fail() {  # fail MESSAGE: the error line, then the daemons' logs, exit 1
  err "$*"
  show_logs "$logs"/slurmctld.out "$logs"/slurmctld.log "$logs"/slurmd.out "$logs"/slurmd.log
  exit 1
}

fail_munge() {  # fail_munge MESSAGE: the error line, then munged's log, exit 1
  err "$*"
  show_logs "$logs"/munged.out /var/log/munge/munged.log
  exit 1
}

# wait_for SECONDS COMMAND...: polls COMMAND every 0.5 s; 0 when it succeeded in time.
wait_for() {
  local deadline=$((SECONDS + $1))
  shift
  until "$@"; do
    ((SECONDS < deadline)) || return 1
    sleep 0.5
  done
}

node_state() { sinfo -h -N -n "$node" -o '%T' 2>/dev/null | head -n1; }
node_idle() { pid_of slurmd >/dev/null && [ "$(node_state)" = idle ]; }
ctld_up() { pid_of slurmctld >/dev/null && scontrol ping 2>/dev/null | grep -q 'is UP'; }
port_in_use() { (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
gone() { ! alive "$1"; }
no_jobs() { [ -z "$(squeue -h -o %i 2>/dev/null)" ]; }

# Processes of this cluster's jobs: slurmstepd (Debian: slurmstepd-wlm) keeps
# STATE_DIR/log/slurmd.log open.
stepd_pids() {
  local p fd
  for p in /proc/[0-9]*; do
    case "$(readlink "$p/exe" 2>/dev/null)" in */slurmstepd*) ;; *) continue ;; esac
    for fd in "$p"/fd/*; do
      if [ "$(readlink "$fd" 2>/dev/null)" = "$logs/slurmd.log" ]; then
        echo "${p#/proc/}"
        break
      fi
    done
  done
}

start_munge() {
  if munge_works; then
    return 0
  fi
  command -v munged >/dev/null || fail_munge "munged not found: apt-get install munge"
  mkdir -p /run/munge /var/log/munge /var/lib/munge /etc/munge
  chown munge:munge /run/munge /var/log/munge /var/lib/munge /etc/munge
  chmod 0755 /run/munge
  chmod 0700 /etc/munge /var/log/munge
  chmod 0711 /var/lib/munge
  if [ ! -s /etc/munge/munge.key ]; then
    say "creating the munge key /etc/munge/munge.key"
    if command -v mungekey >/dev/null; then
      mungekey --create --keyfile=/etc/munge/munge.key
    elif [ -x /usr/sbin/create-munge-key ]; then
      /usr/sbin/create-munge-key -f
    else
      fail_munge "no munge key, and neither mungekey nor create-munge-key to make one"
    fi
    chown munge:munge /etc/munge/munge.key
    chmod 0600 /etc/munge/munge.key
  fi
  rm -f "$munge_marker"
  runuser -u munge -- munged >"$logs/munged.out" 2>&1 || fail_munge "munged did not start"
  wait_for 10 munge_works || fail_munge "munged runs but cannot make and decode a credential"
  if [ -s /run/munge/munged.pid ]; then
    cp /run/munge/munged.pid "$munge_marker"  # only then does `stop` stop it
  fi
  say "started munged (pid $(cat "$munge_marker" 2>/dev/null || echo '?'))"
}

write_conf() {
  local cpus mem_kb mem
  cpus=$(nproc)
  mem_kb=$(awk '/^MemTotal:/ {print $2}' /proc/meminfo)
  mem=$((mem_kb * 95 / 100 / 1024))  # MiB, a little under the machine's
  mkdir -p "$state/ctld" "$state/spool" "$logs"
  : >"$state/plugstack.conf"
  cat >"$conf" <<EOF
# Written by scripts/slurm_local.sh start: a single-node Slurm cluster in $state.
ClusterName=facetween-local
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$munge_socket
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$logs/slurmctld.log
SlurmdLogFile=$logs/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
PlugStackConfig=$state/plugstack.conf
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SlurmdParameters=config_overrides
MpiDefault=none
ReturnToService=2
MailProg=/bin/true
MinJobAge=300
KillWait=5
MaxArraySize=10001
NodeName=$node NodeAddr=127.0.0.1 NodeHostname=$node CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
}

do_start() {
  local ctld slurmd
  ctld=$(pid_of slurmctld || true)
  slurmd=$(pid_of slurmd || true)
  if [ -n "$ctld" ] && [ -n "$slurmd" ] && [ -s "$conf" ]; then
    say "already running in $state (slurmctld $ctld, slurmd $slurmd)"
    exit 0
  fi
  [ "$(id -u)" -eq 0 ] || fail "needs root (SlurmUser=root; slurmd starts the jobs)"
  local d
  for d in slurmctld slurmd sinfo scontrol; do
    command -v "$d" >/dev/null || fail "$d not found: apt-get install slurm-wlm"
  done
  mkdir -p "$logs"
  if [ -z "$ctld" ] && [ -z "$slurmd" ]; then
    write_conf  # only while nothing of the cluster runs
    for d in slurmctld slurmd; do  # fresh logs, the last start's kept as *.log.1
      if [ -e "$logs/$d.log" ]; then mv -f "$logs/$d.log" "$logs/$d.log.1"; fi
    done
  fi
  start_munge

  if [ -z "$ctld" ]; then
    port_in_use "$port" &&
      fail "port $port is in use (another Slurm cluster?); set FACETWEEN_SLURM_PORT to another"
    rm -f "$state/slurmctld.pid"
    # -c: no jobs recovered from a cluster that was not stopped (stop cancels them all)
    slurmctld -c -f "$conf" >"$logs/slurmctld.out" 2>&1 || fail "slurmctld did not start"
    wait_for "$timeout" ctld_up || fail "slurmctld did not answer within ${timeout} s"
  fi
  if [ -z "$slurmd" ]; then
    port_in_use $((port + 1)) &&
      fail "port $((port + 1)) is in use (another slurmd?); set FACETWEEN_SLURM_PORT to another"
    rm -f "$state/slurmd.pid"
    slurmd -f "$conf" -N "$node" >"$logs/slurmd.out" 2>&1 || fail "slurmd did not start"
  fi
  if ! wait_for "$timeout" node_idle; then
    fail "node $node is not idle after ${timeout} s (state: $(node_state || true))"
  fi
  say "running in $state: node $node idle, partition debug"
  say "use it with: eval \"\$($0 env $state)\""
}

# stop_pid NAME PID: SIGTERM, up to 15 s, then SIGKILL.
stop_pid() {
  local name=$1 pid=$2
  alive "$pid" || return 0
  kill -TERM "$pid" 2>/dev/null || return 0
  if ! wait_for 15 gone "$pid"; then
    say "$name ($pid) still runs after 15 s: SIGKILL"
    kill -KILL "$pid" 2>/dev/null || true
    wait_for 5 gone "$pid" || true
  fi
}

# kill_tree PID: SIGKILL to PID and every process below it.
kill_tree() {
  local pids=("$1") i=0 c
  while ((i < ${#pids[@]})); do
    for c in $(pgrep -P "${pids[i]}" || true); do pids+=("$c"); done
    i=$((i + 1))
  done
  kill -KILL "${pids[@]}" 2>/dev/null || true
  for c in "${pids[@]}"; do wait_for 5 gone "$c" || true; done
}

# The pids of the slurmctld and slurmd processes alive on this machine (any cluster's).
other_slurm_daemons() {
  local p
  for p in $(pgrep -x slurmctld; pgrep -x slurmd); do
    if alive "$p"; then printf '%s ' "$p"; fi
  done
  return 0
}

do_stop() {
  local ctld slurmd munged other p stopped=0
  ctld=$(pid_of slurmctld || true)
  slurmd=$(pid_of slurmd || true)
  # The jobs first, so that no job step outlives the daemons.
  if [ -n "$ctld" ] && [ -s "$conf" ]; then
    if ! no_jobs; then
      say "cancelling the cluster's jobs"
      scancel --quiet --partition=debug 2>/dev/null || true
      wait_for 20 no_jobs ||
        say "jobs still listed after 20 s; stopping anyway"
    fi
  fi
  if [ -n "$slurmd" ]; then stop_pid slurmd "$slurmd"; stopped=1; fi
  if [ -n "$ctld" ]; then stop_pid slurmctld "$ctld"; stopped=1; fi
  # Job steps whose slurmd is gone (killed, not stopped): the step and its tasks.
  for p in $(stepd_pids); do
    say "job step process slurmstepd ($p) left without its slurmd: killing it and its tasks"
    kill_tree "$p"
    stopped=1
  done
  rm -f "$state/slurmctld.pid" "$state/slurmd.pid"
  if munged=$(pid_of "$munge_marker"); then
    other=$(other_slurm_daemons)
    if [ -n "$other" ]; then
      say "munged ($munged) left running: Slurm daemons (${other% }) on this machine use it"
    else
      stop_pid munged "$munged"
      rm -f "$munge_marker"
      say "stopped munged"
    fi
  else
    rm -f "$munge_marker"
  fi
  if ((stopped)); then say "stopped the cluster in $state"; else say "not running in $state"; fi
}

do_status() {
  local ctld slurmd munged
  ctld=$(pid_of slurmctld || true)
  slurmd=$(pid_of slurmd || true)
  munged=$(pid_of "$munge_marker" || true)
  echo "state dir: $state"
  echo "slurmctld: ${ctld:-not running}"
  echo "slurmd:    ${slurmd:-not running}"
  if munge_works; then
    echo "munged:    running${munged:+ (pid $munged, started by $prog)}"
  else
    echo "munged:    not running"
  fi
  if [ -n "$ctld" ] && [ -n "$slurmd" ]; then
    sinfo -N -o '%N %P %T %c %m' 2>/dev/null || true
    exit 0
  fi
  exit 3
}

case "$cmd" in
  start) do_start ;;
  stop) do_stop ;;
  status) do_status ;;
esac
