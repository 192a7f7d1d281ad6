#!/usr/bin/env bash
# A real, one-node Slurm for the tests (and for trying `s2v compare --launcher slurm` on one
# machine): Debian's slurmctld/slurmd/slurm-client and munge, configured for this machine
# under a private folder, with daemons that only this script starts and stops.
#
#   tools/slurm_harness.sh start [DIR]   install what is missing (root, apt), write DIR/slurm.conf,
#                                        start munged, slurmctld and slurmd, wait for the node
#   tools/slurm_harness.sh stop [DIR]    stop the daemons started in DIR (by their pid files)
#   tools/slurm_harness.sh env [DIR]     print `export SLURM_CONF=...` for the client commands
#
# DIR defaults to /tmp/s2v-slurm-$UID. Nothing outside DIR is configured: clients find the
# cluster through SLURM_CONF=DIR/slurm.conf, munge listens on DIR/munge.socket with its own
# key, and the ports (S2V_SLURM_PORT, default 16817, and the next one) avoid a system Slurm.
# No cgroups (proctrack/linuxproc, task/none) and no accounting daemon: `sacct` reports that
# accounting is disabled, which `s2v compare --status` says instead of failing.
# Exit codes: 0 done; 1 error; 3 cannot run here (not root and packages missing) — the
# reason is printed on stderr as `SKIPPED: ...`.
set -euo pipefail

CMD="${1:-}"
DIR="${2:-/tmp/s2v-slurm-$(id -u)}"
PORT="${S2V_SLURM_PORT:-16817}"
PACKAGES=(slurmctld slurmd slurm-client munge)

log() { printf '[slurm-harness] %s\n' "$*" >&2; }
die() { log "error: $*"; exit 1; }

have_binaries() {
  command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v sbatch >/dev/null \
    && command -v munged >/dev/null
}

install_packages() {
  have_binaries && return
  if [[ $(id -u) -ne 0 ]]; then
    printf 'SKIPPED: Slurm/munge are not installed and this user (uid %s) is not root, so `apt-get install %s` cannot run\n' \
      "$(id -u)" "${PACKAGES[*]}" >&2
    exit 3
  fi
  log "installing ${PACKAGES[*]} from Debian"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${PACKAGES[@]}" >&2
  have_binaries || die "the packages installed but slurmctld/slurmd/sbatch/munged are not on PATH"
}

pid_alive() { [[ -f "$1" ]] && kill -0 "$(cat "$1")" 2>/dev/null; }

write_config() {
  mkdir -p "$DIR"/{state,spool,munge,logs}
  chmod 700 "$DIR" "$DIR/munge"
  # Its own munge key, so nothing here depends on (or changes) /etc/munge.
  if [[ ! -s "$DIR/munge/munge.key" ]]; then
    dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
    chmod 600 "$DIR/munge/munge.key"
  fi
  local host node
  host=$(hostname -s)
  # This machine as slurmd sees it (CPUs, sockets, cores, memory), so the node is never
  # drained for claiming more than it has.
  node=$(slurmd -C | head -n 1)
  [[ "$node" == NodeName=* ]] || die "slurmd -C printed no node line: $node"
  local user
  user=$(id -un)
  cat > "$DIR/slurm.conf" <<EOF
# Written by tools/slurm_harness.sh: a one-node cluster for s2v's tests.
ClusterName=s2vharness
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$PORT
SlurmdPort=$((PORT + 1))
SlurmUser=$user
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$DIR/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/logs/slurmctld.log
SlurmdLogFile=$DIR/logs/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
# Finished jobs leave squeue after 30 s (then `s2v compare --status` asks sacct, which has no
# database here and says so).
MinJobAge=30
KillWait=30
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  # slurmd reads cgroup.conf only with cgroup plugins; none are configured.
}

wait_node_idle() {
  local i state
  for ((i = 0; i < 120; i++)); do
    state=$(SLURM_CONF="$DIR/slurm.conf" sinfo -h -N -o '%T' 2>/dev/null | head -n 1 || true)
    case "$state" in
      idle*|mixed*|allocated*) return 0 ;;
      down*|drain*)
        SLURM_CONF="$DIR/slurm.conf" scontrol update nodename="$(hostname -s)" state=resume >/dev/null 2>&1 || true ;;
    esac
    sleep 0.5
  done
  log "the node did not become idle (state '$state'); logs: $DIR/logs"
  tail -n 20 "$DIR/logs/slurmctld.log" "$DIR/logs/slurmd.log" >&2 || true
  return 1
}

start() {
  install_packages
  if pid_alive "$DIR/slurmctld.pid" && pid_alive "$DIR/slurmd.pid" && pid_alive "$DIR/munged.pid"; then
    log "already running in $DIR"
    wait_node_idle
    return
  fi
  stop_daemons quiet
  write_config
  munged --key-file="$DIR/munge/munge.key" --socket="$DIR/munge/munge.socket" \
    --pid-file="$DIR/munged.pid" --log-file="$DIR/logs/munged.log" \
    --seed-file="$DIR/munge/munged.seed" --force \
    || die "munged did not start; see $DIR/logs/munged.log"
  SLURM_CONF="$DIR/slurm.conf" slurmctld -f "$DIR/slurm.conf" -i \
    || die "slurmctld did not start; see $DIR/logs/slurmctld.log"
  SLURM_CONF="$DIR/slurm.conf" slurmd -f "$DIR/slurm.conf" \
    || die "slurmd did not start; see $DIR/logs/slurmd.log"
  wait_node_idle || { stop_daemons quiet; exit 1; }
  log "Slurm is up in $DIR: export SLURM_CONF=$DIR/slurm.conf"
}

# Stops only the daemons whose pid files are in DIR (started by `start`).
stop_daemons() {
  local name pidfile pid i
  for name in slurmd slurmctld munged; do
    pidfile="$DIR/$name.pid"
    pid_alive "$pidfile" || continue
    pid=$(cat "$pidfile")
    kill -TERM "$pid" 2>/dev/null || true
    for ((i = 0; i < 100; i++)); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    if kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; fi
    [[ "${1:-}" == quiet ]] || log "stopped $name ($pid)"
  done
}

case "$CMD" in
  start) start ;;
  stop) stop_daemons ;;
  env) printf 'export SLURM_CONF=%s/slurm.conf\n' "$DIR" ;;
  *) echo "usage: $0 start|stop|env [DIR]" >&2; exit 2 ;;
esac
