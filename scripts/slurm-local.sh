#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for the Monte Carlo batch test.
#
#   eval "$(scripts/slurm-local.sh start)"   # installs if missing, configures, starts, waits
#   scripts/slurm-local.sh status            # sinfo and squeue
#   scripts/slurm-local.sh stop              # stops slurmd, slurmctld and munged
#
# `start` installs Debian's slurm-wlm and munge when they are missing (as
# root, with apt-get), writes a slurm.conf for one node named after
# `hostname -s` with the CPUs and memory `slurmd -C` reports, starts munged,
# slurmctld and slurmd, and waits until `sinfo` shows the node idle. The
# configuration and the daemons' state and logs live in one folder,
# $ADAPTID_SLURM_DIR (default: adaptid-slurm in the temporary folder), and
# nothing outside it is configured: the commands find the cluster through
# SLURM_CONF, which `start` prints on stdout as an `export` line (everything
# else goes to stderr). No cgroups are needed: processes are tracked by
# proctrack/linuxproc, tasks are not confined (task/none), and there is no
# accounting database (squeue and scontrol show the jobs; sacct does not).
set -euo pipefail

dir="${ADAPTID_SLURM_DIR:-${TMPDIR:-/tmp}/adaptid-slurm}"
conf="${dir}/slurm.conf"

log() { echo "slurm-local: $*" >&2; }
die() { log "error: $*"; exit 1; }

install_if_missing() {
  local missing=()
  command -v slurmctld >/dev/null || missing+=(slurmctld)
  command -v slurmd >/dev/null || missing+=(slurmd)
  command -v sbatch >/dev/null || missing+=(slurm-client)
  command -v munged >/dev/null || missing+=(munge)
  if ((${#missing[@]})); then
    [[ $(id -u) -eq 0 ]] || die "${missing[*]} missing, and installing them needs root"
    log "installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -q >&2
    apt-get install -y -q --no-install-recommends "${missing[@]}" >&2
  fi
}

start_munge() {
  # munged refuses a key readable by others, or not owned by its user.
  if [[ ! -s /etc/munge/munge.key ]]; then
    log "creating /etc/munge/munge.key"
    mkdir -p /etc/munge
    if command -v mungekey >/dev/null; then
      mungekey --create --force >&2
    else
      dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
    fi
  fi
  chown munge:munge /etc/munge /etc/munge/munge.key
  chmod 0700 /etc/munge
  chmod 0400 /etc/munge/munge.key
  mkdir -p /run/munge /var/lib/munge /var/log/munge
  chown munge:munge /run/munge /var/lib/munge /var/log/munge
  chmod 0755 /run/munge
  if munge -n </dev/null 2>/dev/null | unmunge >/dev/null 2>&1; then
    return
  fi
  log "starting munged"
  runuser -u munge -- munged >&2
  for _ in $(seq 50); do
    munge -n </dev/null 2>/dev/null | unmunge >/dev/null 2>&1 && return
    sleep 0.1
  done
  die "munged does not answer (see /var/log/munge/munged.log)"
}

write_conf() {
  local host node
  host="$(hostname -s)"
  # slurmd -C prints this machine's node line: NodeName=… CPUs=… RealMemory=…
  node="$(slurmd -C | head -n 1)"
  [[ "${node}" == NodeName=* ]] || die "slurmd -C printed no node line: ${node}"
  mkdir -p "${dir}/ctld" "${dir}/d"
  cat >"${conf}" <<EOF
# A one-node cluster on ${host}, written by slurm-local.sh.
ClusterName=adaptid-local
SlurmctldHost=${host}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=${dir}/ctld
SlurmdSpoolDir=${dir}/d
SlurmctldPidFile=${dir}/slurmctld.pid
SlurmdPidFile=${dir}/slurmd.pid
SlurmctldLogFile=${dir}/slurmctld.log
SlurmdLogFile=${dir}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
MinJobAge=3600
${node%% UpTime=*} State=UNKNOWN
PartitionName=local Nodes=${host} Default=YES MaxTime=INFINITE State=UP
EOF
}

running() { [[ -s "$1" ]] && kill -0 "$(cat "$1")" 2>/dev/null; }

start() {
  [[ $(id -u) -eq 0 ]] || die "start needs root (slurmd runs jobs as any user)"
  install_if_missing
  start_munge
  write_conf
  export SLURM_CONF="${conf}"
  if ! running "${dir}/slurmctld.pid"; then
    log "starting slurmctld"
    # -c: a clean start, without the jobs of an earlier run of this script.
    slurmctld -c -f "${conf}" >&2
  fi
  if ! running "${dir}/slurmd.pid"; then
    log "starting slurmd"
    slurmd -f "${conf}" >&2
  fi
  local host state
  host="$(hostname -s)"
  for _ in $(seq 120); do
    state="$(sinfo -h -n "${host}" -o %t 2>/dev/null || true)"
    if [[ "${state}" == idle ]]; then
      log "node ${host} idle ($(sinfo -h -o '%c CPUs' -n "${host}"))"
      echo "export SLURM_CONF=${conf}"
      return
    fi
    sleep 0.5
  done
  log "slurmctld log:"; tail -n 20 "${dir}/slurmctld.log" >&2 || true
  log "slurmd log:"; tail -n 20 "${dir}/slurmd.log" >&2 || true
  die "node ${host} is not idle after 60 s (state: ${state:-none})"
}

stop() {
  for daemon in slurmd slurmctld; do
    if running "${dir}/${daemon}.pid"; then
      log "stopping ${daemon}"
      kill "$(cat "${dir}/${daemon}.pid")"
    fi
  done
  if [[ -s /run/munge/munged.pid ]] && kill -0 "$(cat /run/munge/munged.pid)" 2>/dev/null; then
    log "stopping munged"
    kill "$(cat /run/munge/munged.pid)"
  fi
}

status() {
  export SLURM_CONF="${conf}"
  sinfo
  squeue
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) status ;;
  *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
