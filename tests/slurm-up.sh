#!/usr/bin/env bash
# Installs (when missing) and starts a single-node Slurm on this machine, for the Slurm tests
# (`cargo test --test slurm`) and for trying `rlrt run --slurm` by hand. Needs root (it writes
# /etc/slurm and /etc/munge and starts munged, slurmctld and slurmd); Debian's `slurm-wlm` and
# `munge` packages; no systemd or cgroups needed. Stop it with `scontrol shutdown` and
# `kill $(cat /run/munge/munged.pid)`.
#   CPUS   CPUs the node offers (default: nproc)
#   MEM_MB memory the node offers in MiB (default: 3/4 of MemTotal)
set -euo pipefail
[ "$(id -u)" = 0 ] || { echo "slurm-up.sh: run as root (it writes /etc/slurm and starts daemons)" >&2; exit 1; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  echo "== installing slurm-wlm and munge"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi

host=$(hostname -s)
cpus=${CPUS:-$(nproc)}
mem=${MEM_MB:-$(awk '/MemTotal/ {print int($2 / 1024 * 3 / 4)}' /proc/meminfo)}
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge /etc/munge

if [ ! -s /etc/munge/munge.key ]; then
  dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
fi
chown munge:munge /etc/munge/munge.key /run/munge
chmod 400 /etc/munge/munge.key
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  su -s /bin/sh munge -c /usr/sbin/munged
  for _ in $(seq 20); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.5; done
fi
munge -n | unmunge >/dev/null || { echo "slurm-up.sh: munged did not start" >&2; exit 1; }

cat > /etc/slurm/slurm.conf <<CONF
# Single-node Slurm written by tests/slurm-up.sh
ClusterName=local
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
KillWait=30
MinJobAge=300
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF

if ! scontrol ping 2>/dev/null | grep -q UP; then
  slurmctld
fi
if ! pgrep -x slurmd >/dev/null; then
  slurmd
fi
for _ in $(seq 60); do
  if sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then
    echo "slurm-up.sh: Slurm is up on $host ($cpus CPUs, $mem MiB): $(sinfo -h -o '%P %t %D')"
    exit 0
  fi
  sleep 1
done
echo "slurm-up.sh: the node did not become idle; see /var/log/slurm/slurmctld.log and slurmd.log:" >&2
tail -n 20 /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log >&2 || true
exit 1
