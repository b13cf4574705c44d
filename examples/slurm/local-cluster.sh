#!/usr/bin/env bash
# A single-node Slurm on this machine, for trying campaign job arrays (and for CI):
#   examples/slurm/local-cluster.sh up     # install if needed, configure, start
#   examples/slurm/local-cluster.sh down   # stop the daemons it started
# Needs root (Debian's slurm-wlm and munge). Writes /etc/slurm/slurm.conf and a munge
# key only if there are none. A daemon that already serves (munge answers, slurmctld
# answers a ping, the node responds) is used, not started again. The daemons it starts
# run in the foreground of their own session, so the pid it records in
# /run/vinebench-slurm/<daemon>.pid (with the process's start time) is the daemon's;
# `down` stops exactly those pids, never a process by its name, and says so when a
# recorded pid is gone or now belongs to another program.
set -euo pipefail
state=/run/vinebench-slurm
cmd="${1:-up}"

# The start time of process $1 (clock ticks after boot; field 22 of /proc/PID/stat),
# or nothing if there is no such process.
start_time() {
  local stat
  stat="$(cat "/proc/$1/stat" 2>/dev/null)" || return 0
  # The command name (field 2) may hold spaces: count fields after its closing ')'.
  stat="${stat##*) }"
  echo "$stat" | cut -d' ' -f20
}

# Whether the pid recorded for daemon $1 is still that process: same pid, same name,
# same start time. Prints why not on stderr when $2 is "say".
is_ours() {
  local d="$1" file="$state/$1.pid" pid started comm
  [ -f "$file" ] || return 1
  read -r pid started < "$file" || return 1
  if [ ! -d "/proc/$pid" ]; then
    [ "${2:-}" = say ] && echo "$d: recorded pid $pid is gone (it stopped by itself)" >&2
    return 1
  fi
  comm="$(cat "/proc/$pid/comm" 2>/dev/null || true)"
  if [ "$comm" != "$d" ]; then
    [ "${2:-}" = say ] && echo "$d: recorded pid $pid now belongs to another program ($comm); left alone" >&2
    return 1
  fi
  if [ "$(start_time "$pid")" != "$started" ]; then
    [ "${2:-}" = say ] && echo "$d: recorded pid $pid is a later $d than the one started here; left alone" >&2
    return 1
  fi
}

# Starts daemon $1 (the command after it, which must run in the foreground and exec
# into a process named $1) in its own session, and records its pid and start time.
start_daemon() {
  local d="$1" pid comm
  shift
  setsid "$@" </dev/null >>"$state/$d.out" 2>&1 &
  pid=$!
  # setsid and setpriv exec into the daemon: the pid is the daemon's once it has.
  for _ in $(seq 1 50); do
    comm="$(cat "/proc/$pid/comm" 2>/dev/null || true)"
    [ "$comm" = "$d" ] && break
    [ -d "/proc/$pid" ] || break
    sleep 0.1
  done
  if [ "$comm" != "$d" ]; then
    echo "$d did not start (pid $pid is ${comm:-gone}); see $state/$d.out" >&2
    tail -n 20 "$state/$d.out" >&2 || true
    exit 1
  fi
  echo "$pid $(start_time "$pid")" > "$state/$d.pid"
  echo "started $d (pid $pid)"
}

down() {
  # Only the pids this script recorded, newest daemon first; wait until each is gone.
  local d pid started
  for d in slurmd slurmctld munged; do
    [ -f "$state/$d.pid" ] || continue
    if is_ours "$d" say; then
      read -r pid started < "$state/$d.pid"
      kill -TERM "$pid" 2>/dev/null || true
      for _ in $(seq 1 40); do is_ours "$d" || break; sleep 0.25; done
      if is_ours "$d"; then
        echo "$d (pid $pid) still runs 10 s after SIGTERM" >&2
        continue
      fi
      echo "stopped $d (pid $pid)"
    fi
    rm -f "$state/$d.pid"
  done
}

if [ "$cmd" = down ]; then down; exit 0; fi
if [ "$cmd" != up ]; then echo "usage: $0 up|down" >&2; exit 2; fi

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
munge_works() { munge -n </dev/null 2>/dev/null | unmunge >/dev/null 2>&1; }
if is_ours munged; then
  :
elif munge_works; then
  echo "munge already answers: using that daemon"
else
  if id munge >/dev/null 2>&1; then
    start_daemon munged setpriv --reuid=munge --regid=munge --init-groups \
      /usr/sbin/munged --foreground
  else
    start_daemon munged /usr/sbin/munged --foreground --force
  fi
  for _ in $(seq 1 20); do munge_works && break; sleep 0.25; done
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
if is_ours slurmctld; then
  :
elif scontrol ping 2>/dev/null | grep -q "is UP"; then
  echo "slurmctld already answers: using it"
else
  start_daemon slurmctld /usr/sbin/slurmctld -D
  for _ in $(seq 1 20); do scontrol ping 2>/dev/null | grep -q "is UP" && break; sleep 0.5; done
fi
# The node responds (its state has no '*') when a slurmd serves it.
node_state() { scontrol show node localhost -o 2>/dev/null | grep -o 'State=[^ ]*' || true; }
if is_ours slurmd; then
  :
elif node_state | grep -qv '[*]\|UNKNOWN\|DOWN' && [ -n "$(node_state)" ]; then
  echo "a slurmd already serves the node: using it"
else
  start_daemon slurmd /usr/sbin/slurmd -D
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
