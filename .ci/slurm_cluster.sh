#!/usr/bin/env bash
# A throw-away single-node SLURM for the tests (tests/test_slurm.py): one node with this machine's
# CPUs and memory, one partition, no accounting, no cgroups. Needs root (it installs with apt-get
# when slurmctld / munged are missing, and runs munged as the `munge` user).
#
#   .ci/slurm_cluster.sh start    # install if missing, write the config, start munged + slurmctld + slurmd,
#                                 # wait until the node is idle; prints `export SLURM_CONF=...`
#   .ci/slurm_cluster.sh stop     # cancel its jobs, stop the daemons by their recorded PIDs, remove the state
#   .ci/slurm_cluster.sh status   # sinfo of the running cluster
#
# Everything lives in $SURGE_SLURM_DIR (default /tmp/surge-bench-slurm): slurm.conf (the daemons and
# clients read it through SLURM_CONF, nothing is written to /etc), munge key and socket, logs, state,
# and `pids` (one daemon PID per line: what `stop` kills, never a process found by its name).
# Settings (facts from issue 23): proctrack/linuxproc + task/none (no cgroup config), select/cons_tres
# with CR_CPU, RealMemory = the machine's memory less 512 MB (>= the --mem submitit asks for), KillWait 2 s
# so a cancelled job dies at once (submitit's job process ignores the first SIGTERM). SLURM's ports
# 6817 / 6818 must be free: one such cluster per machine.
set -euo pipefail

DIR=${SURGE_SLURM_DIR:-/tmp/surge-bench-slurm}
CONF=$DIR/slurm.conf
PIDS=$DIR/pids

log() { echo "slurm_cluster: $*" >&2; }

install_missing() {
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null \
     && command -v sbatch >/dev/null; then
    return
  fi
  log "installing slurm-wlm and munge with apt-get"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
}

write_config() {
  local host cpus mem_mb
  host=$(hostname -s)
  cpus=$(nproc)
  mem_mb=$(( $(awk '/^MemTotal:/ {print $2}' /proc/meminfo) / 1024 - 512 ))
  mkdir -p "$DIR"/state "$DIR"/spool "$DIR"/log "$DIR"/munge
  chmod 755 "$DIR"
  cat >"$CONF" <<EOF
# written by .ci/slurm_cluster.sh: a single-node test cluster
ClusterName=surgebench
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$DIR/munge/munge.socket
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
SlurmdParameters=config_overrides
ReturnToService=2
KillWait=2
MinJobAge=600
InactiveLimit=0
NodeName=$host CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  # munge: its own key and socket in $DIR/munge, owned by the munge user (munged refuses anything laxer)
  if [ ! -s "$DIR/munge/munge.key" ]; then
    dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
  fi
  chown -R munge:munge "$DIR/munge"
  chmod 755 "$DIR/munge"  # clients reach the socket through it; the key itself is 0600
  chmod 600 "$DIR/munge/munge.key"
}

pid_of() { cat "$1" 2>/dev/null || true; }

wait_for() {  # wait_for SECONDS COMMAND...: poll every 0.2 s until COMMAND succeeds
  local limit=$1; shift
  local end=$((SECONDS + limit))
  until "$@" >/dev/null 2>&1; do
    if [ "$SECONDS" -ge "$end" ]; then return 1; fi
    sleep 0.2
  done
}

node_idle() { [ "$(SLURM_CONF=$CONF sinfo -h -N -o %T 2>/dev/null | head -1)" = "idle" ]; }

start() {
  if [ -s "$PIDS" ]; then
    log "already started ($PIDS); stop it first"
    exit 1
  fi
  install_missing
  write_config
  : >"$PIDS"
  runuser -u munge -- munged --key-file="$DIR/munge/munge.key" --socket="$DIR/munge/munge.socket" \
    --pid-file="$DIR/munge/munged.pid" --log-file="$DIR/munge/munged.log" --seed-file="$DIR/munge/munged.seed"
  wait_for 10 test -s "$DIR/munge/munged.pid" || { log "munged did not start: $DIR/munge/munged.log"; exit 1; }
  pid_of "$DIR/munge/munged.pid" >>"$PIDS"
  SLURM_CONF=$CONF slurmctld -f "$CONF"
  wait_for 10 test -s "$DIR/slurmctld.pid" || { log "slurmctld did not start: $DIR/log/slurmctld.log"; exit 1; }
  pid_of "$DIR/slurmctld.pid" >>"$PIDS"
  SLURM_CONF=$CONF slurmd -f "$CONF"
  wait_for 10 test -s "$DIR/slurmd.pid" || { log "slurmd did not start: $DIR/log/slurmd.log"; exit 1; }
  pid_of "$DIR/slurmd.pid" >>"$PIDS"
  if ! wait_for 30 node_idle; then
    log "the node is not idle after 30 s:"
    SLURM_CONF=$CONF sinfo -N -l >&2 || true
    tail -5 "$DIR/log/slurmctld.log" "$DIR/log/slurmd.log" >&2 || true
    exit 1
  fi
  log "up: $(SLURM_CONF=$CONF sinfo -h -N -o '%N %T %c CPUs %m MB') (daemon PIDs $(tr '\n' ' ' <"$PIDS"))"
  echo "export SLURM_CONF=$CONF"
}

stop() {
  if [ ! -f "$PIDS" ]; then
    log "not started ($PIDS missing)"
    return 0
  fi
  # this cluster's own jobs first, so no job step outlives the daemons
  local jobs
  jobs=$(SLURM_CONF=$CONF squeue -h -o %A 2>/dev/null || true)
  if [ -n "$jobs" ]; then
    # shellcheck disable=SC2086
    SLURM_CONF=$CONF scancel $jobs 2>/dev/null || true
    wait_for 15 test -z "$(SLURM_CONF=$CONF squeue -h -o %A 2>/dev/null)" || true
  fi
  local pid
  for pid in $(tac "$PIDS"); do  # slurmd, slurmctld, munged
    kill -TERM "$pid" 2>/dev/null || true
  done
  for pid in $(tac "$PIDS"); do
    wait_for 10 bash -c "! kill -0 $pid" || kill -KILL "$pid" 2>/dev/null || true
  done
  rm -rf "$DIR"
  log "stopped"
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) SLURM_CONF=$CONF sinfo -N -l ;;
  *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
