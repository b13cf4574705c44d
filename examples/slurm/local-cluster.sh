#!/usr/bin/env bash
# A single-node Slurm on this machine, for trying campaign job arrays (and for CI):
#   examples/slurm/local-cluster.sh up     # install if needed, configure, start
#   examples/slurm/local-cluster.sh down   # stop the daemons it started
# Needs root (Debian's slurm-wlm and munge). Writes /etc/slurm/slurm.conf and a munge
# key only if there are none; marks the daemons it started in /run/vinebench-slurm, and
# `down` stops only those.
set -euo pipefail
state=/run/vinebench-slurm
cmd="${1:-up}"

down() {
  # Only the daemons this script started (a marker each), and wait until they are gone.
  for d in slurmd slurmctld munged; do
    if [ -f "$state/$d.started" ]; then
      pkill -x "$d" 2>/dev/null || true
      for _ in $(seq 1 20); do pgrep -x "$d" >/dev/null || break; sleep 0.5; done
      rm -f "$state/$d.started"
    fi
  done
}

if [ "$cmd" = down ]; then down; exit 0; fi

if ! command -v sbatch >/dev/null 2>&1 || ! command -v munged >/dev/null 2>&1; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi
mkdir -p "$state"

# munge: a key, its directories owned by munge, the daemon.
if [ ! -f /etc/munge/munge.key ]; then mungekey --create >/dev/null 2>&1 || mungekey -c; fi
mkdir -p /etc/munge /var/lib/munge /var/log/munge /run/munge
chown -R munge:munge /etc/munge /var/lib/munge /var/log/munge /run/munge
chmod 0700 /etc/munge /var/lib/munge /var/log/munge
chmod 0755 /run/munge
if ! pgrep -x munged >/dev/null; then
  su -s /bin/sh munge -c "/usr/sbin/munged --force" 2>/dev/null || /usr/sbin/munged --force
  touch "$state/munged.started"
  sleep 1
fi

mkdir -p /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /etc/slurm
cpus=$(nproc)
if [ ! -f /etc/slurm/slurm.conf ]; then
  cat > /etc/slurm/slurm.conf <<CONF
ClusterName=local
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
NodeName=localhost CPUs=$cpus State=UNKNOWN
PartitionName=main Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
fi
if ! pgrep -x slurmctld >/dev/null; then
  /usr/sbin/slurmctld
  touch "$state/slurmctld.started"
  sleep 1
fi
if ! pgrep -x slurmd >/dev/null; then
  /usr/sbin/slurmd
  touch "$state/slurmd.started"
  sleep 1
fi
# Wait until the node takes jobs.
for _ in $(seq 1 30); do
  if sinfo -h -o "%t" 2>/dev/null | grep -q "idle\|mix\|alloc"; then
    sinfo
    exit 0
  fi
  scontrol update nodename=localhost state=resume >/dev/null 2>&1 || true
  sleep 1
done
echo "slurm did not come up; see /var/log/slurm" >&2
sinfo >&2 || true
exit 1
