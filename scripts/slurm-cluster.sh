#!/usr/bin/env bash
# A real one-node Slurm cluster on localhost for the sweep test (Debian 12's slurmctld,
# slurmd, slurm-client and munge; no systemd, no cgroups, no accounting database).
#
#   bash scripts/slurm-cluster.sh install   # apt, --no-install-recommends (needs root)
#   BASE=DIR bash scripts/slurm-cluster.sh start   # daemons under DIR; prints SLURM_CONF
#   BASE=DIR bash scripts/slurm-cluster.sh stop    # stops them by the PIDs recorded at start
#
# Clients find the cluster with `export SLURM_CONF=$BASE/etc/slurm.conf`.
set -euo pipefail
BASE=${BASE:-/tmp/pgae-slurm}
ETC=$BASE/etc RUN=$BASE/run LOG=$BASE/log MUNGE=$BASE/munge
export SLURM_CONF=$ETC/slurm.conf

do_install() {
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null \
     && command -v sbatch >/dev/null && command -v munged >/dev/null; then return; fi
  local sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq >/dev/null 2>&1 || true
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends \
    slurmctld slurmd slurm-client munge >/dev/null
}

do_start() {
  mkdir -p "$ETC" "$RUN" "$LOG" "$BASE/state" "$BASE/spool"
  chmod 755 "$BASE"
  local node
  node=$(/usr/sbin/slurmd -C 2>/dev/null | head -1 | grep '^NodeName=' | sed 's/^NodeName=[^ ]*/NodeName=localhost/' || true)
  [ -n "$node" ] || node="NodeName=localhost CPUs=$(nproc)"
  cat >"$SLURM_CONF" <<CONF
ClusterName=pgae
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=${CTLD_PORT:-6817}
SlurmdPort=${SLURMD_PORT:-6818}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
StateSaveLocation=$BASE/state
SlurmdSpoolDir=$BASE/spool
SlurmctldPidFile=$RUN/slurmctld.pid
SlurmdPidFile=$RUN/slurmd.pid
SlurmctldLogFile=$LOG/slurmctld.log
SlurmdLogFile=$LOG/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
MinJobAge=600
InactiveLimit=0
KillWait=5
Waittime=0
$node NodeAddr=127.0.0.1 NodeHostname=localhost State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
  # munged runs as the owner of its key; /run/munge is normally made by systemd.
  install -d -o munge -g munge -m 0755 "$MUNGE" /run/munge
  if [ ! -s /etc/munge/munge.key ]; then
    install -d -o munge -g munge -m 0700 /etc/munge
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
  fi
  chown munge:munge /etc/munge/munge.key; chmod 0400 /etc/munge/munge.key
  runuser -u munge -- /usr/sbin/munged --pid-file="$MUNGE/munged.pid" --log-file="$MUNGE/munged.log" \
    --seed-file="$MUNGE/munged.seed" --key-file=/etc/munge/munge.key
  for _ in $(seq 50); do [ -S /run/munge/munge.socket.2 ] && break; sleep 0.1; done
  /usr/sbin/slurmctld -D -c -f "$SLURM_CONF" >>"$LOG/slurmctld.out" 2>&1 &
  echo $! >"$RUN/slurmctld.bgpid"
  for _ in $(seq 100); do scontrol ping 2>/dev/null | grep -q 'is UP' && break; sleep 0.2; done
  /usr/sbin/slurmd -D -N localhost -f "$SLURM_CONF" >>"$LOG/slurmd.out" 2>&1 &
  echo $! >"$RUN/slurmd.bgpid"
  local st=""
  for _ in $(seq 150); do
    st=$(sinfo -h -n localhost -o '%t' 2>/dev/null || true)
    [ "$st" = idle ] && break; sleep 0.2
  done
  [ "$st" = idle ] || { echo "slurm: node not idle ('$st')" >&2; tail -20 "$LOG/slurmd.log" >&2 || true; return 1; }
  echo "SLURM_CONF=$SLURM_CONF"
}

stop_pid() {
  local f=$1 pid
  [ -s "$f" ] || return 0
  pid=$(cat "$f")
  if kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid"
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -0 "$pid" 2>/dev/null && kill -KILL "$pid" || true
  fi
  rm -f "$f"
}

do_stop() {
  if [ -s "$RUN/slurmctld.bgpid" ]; then scancel --quiet --user="$(id -un)" 2>/dev/null || true; fi
  stop_pid "$RUN/slurmd.bgpid"
  stop_pid "$RUN/slurmctld.bgpid"
  stop_pid "$MUNGE/munged.pid"
}

case "${1:-}" in
  install) do_install ;;
  start) do_start ;;
  stop) do_stop ;;
  *) echo "usage: slurm-cluster.sh install|start|stop" >&2; exit 2 ;;
esac
