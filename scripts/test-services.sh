#!/usr/bin/env bash
# Start the services the tests use and print their environment as shell `export` lines on stdout
# (everything else goes to stderr), for:   eval "$(bash scripts/test-services.sh)"
#
# PostgreSQL: when run as root, installs Debian's postgresql if missing (Debian 12: 15, Debian 13:
# 17), starts a private throw-away cluster on 127.0.0.1 (port $LMEE_TEST_PG_PORT, default 55432,
# data in /tmp/lmee-test-pg), creates the user and database lmee_test and prints
# LMEE_TEST_PG_URL. Idempotent: a running cluster is reused. Without root nothing is started and
# the PostgreSQL tests skip (unless LMEE_TEST_PG_URL is already set).
#
# Slurm: when run as root, installs Debian's slurm-wlm and munge if missing (Debian 12: Slurm
# 22.05, Debian 13: 24.11) and starts a private single-node cluster "lmeetest" on this machine:
# munged on its own socket and key, slurmctld and slurmd on 127.0.0.1 (ports $LMEE_TEST_SLURM_PORT
# and the next, default 56817, or the next free pair), the node sized from `slurmd -C`, all state
# and logs in /tmp/lmee-test-slurm. No slurmdbd: job states of finished jobs come from the job
# completion log (JobCompType=jobcomp/filetxt), which `sacct --completion` reads. Prints
# SLURM_CONF and LMEE_TEST_SLURM=1, or LMEE_TEST_SLURM_SKIP=<reason> when Slurm cannot start
# (the Slurm tests then skip with that reason). Idempotent: running daemons are reused.
#
#   bash scripts/test-services.sh           # both
#   bash scripts/test-services.sh --slurm   # Slurm only (what the tests/slurm fixture calls)
#   bash scripts/test-services.sh --stop    # stop both and delete their data
set -euo pipefail
say() { echo "test-services: $*" >&2; }
port_busy() { (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
is_root() { [ "$(id -u)" = 0 ]; }

# apt-get install without letting the packages start their own daemons (we run private ones).
apt_install() {
  export DEBIAN_FRONTEND=noninteractive
  local policy=/usr/sbin/policy-rc.d own_policy=0
  if [ ! -e $policy ]; then
    printf '#!/bin/sh\nexit 101\n' > $policy
    chmod 755 $policy
    own_policy=1
  fi
  local rc=0
  { apt-get update -qq && apt-get install -y -qq --no-install-recommends \
      -o Dpkg::Options::=--force-confold "$@"; } >&2 || rc=$?
  [ $own_policy = 1 ] && rm -f $policy
  return $rc
}

# ------------------------------------------------------------------------------------------------
# PostgreSQL

pg_port=${LMEE_TEST_PG_PORT:-55432}
pg_dir=${LMEE_TEST_PG_DIR:-/tmp/lmee-test-pg}
pg_pw=lmee_test

pg_bin() { ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1 || true; }

pg_stop() {
  local bin; bin=$(pg_bin)
  if [ -n "$bin" ] && [ -d "$pg_dir/data" ]; then
    runuser -u postgres -- "$bin/pg_ctl" -D "$pg_dir/data" -m fast stop >&2 || true
  fi
  rm -rf "$pg_dir"
}

pg_start() {
  if [ -n "${LMEE_TEST_PG_URL:-}" ]; then
    say "using the given LMEE_TEST_PG_URL"
    return 0
  fi
  if ! is_root; then
    say "not root: PostgreSQL not started (its tests skip; set LMEE_TEST_PG_URL to use a server)"
    return 0
  fi
  local bin port=$pg_port dir=$pg_dir
  bin=$(pg_bin)
  if [ -z "$bin" ] || [ ! -x "$bin/initdb" ]; then
    say "installing Debian's postgresql"
    # We run our own cluster: do not let the package create and start 'main'.
    mkdir -p /etc/postgresql-common
    [ -e /etc/postgresql-common/createcluster.conf ] || \
      echo "create_main_cluster = false" > /etc/postgresql-common/createcluster.conf
    apt_install postgresql
    bin=$(pg_bin)
  fi
  [ -x "$bin/initdb" ] || { say "no initdb under /usr/lib/postgresql"; return 1; }
  as_pg() { runuser -u postgres -- "$@"; }

  if as_pg "$bin/pg_ctl" -D "$dir/data" status >/dev/null 2>&1; then
    port=$(cat "$dir/port" 2>/dev/null || echo "$port")
  else
    rm -rf "$dir"
    # Another server (or another test root sharing this network) may hold the port: take the next.
    for _ in $(seq 1 50); do port_busy "$port" || break; port=$((port + 1)); done
    port_busy "$port" && { say "no free port near $port"; return 1; }
    mkdir -p "$dir"
    echo "$port" > "$dir/port"
    chown postgres:postgres "$dir"
    chmod 700 "$dir"
    say "initdb $($bin/postgres --version) in $dir"
    as_pg "$bin/initdb" -D "$dir/data" -U postgres --auth-local=trust --auth-host=scram-sha-256 \
      --no-sync -E UTF8 >/dev/null
    as_pg "$bin/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 60 \
      -o "-p $port -k $dir -c listen_addresses=127.0.0.1 -c fsync=off -c synchronous_commit=off -c full_page_writes=off -c max_connections=200" \
      start >&2
  fi
  psql_pg() { as_pg "$bin/psql" -h "$dir" -p "$port" -U postgres -v ON_ERROR_STOP=1 -qtA "$@"; }
  if [ "$(psql_pg -c "SELECT 1 FROM pg_roles WHERE rolname = 'lmee_test'")" != 1 ]; then
    psql_pg -c "CREATE ROLE lmee_test LOGIN PASSWORD '$pg_pw'" >&2
  fi
  if [ "$(psql_pg -c "SELECT 1 FROM pg_database WHERE datname = 'lmee_test'")" != 1 ]; then
    psql_pg -c "CREATE DATABASE lmee_test OWNER lmee_test" >&2
  fi
  say "PostgreSQL on 127.0.0.1:$port, database lmee_test"
  echo "export LMEE_TEST_PG_URL=postgresql+psycopg://lmee_test:$pg_pw@127.0.0.1:$port/lmee_test"
}

# ------------------------------------------------------------------------------------------------
# Slurm

sl_port=${LMEE_TEST_SLURM_PORT:-56817}
sl_dir=${LMEE_TEST_SLURM_DIR:-/tmp/lmee-test-slurm}
sl_conf=$sl_dir/slurm.conf
# Changes of the configuration below bump this: running daemons of an older one are restarted.
sl_conf_id="lmee-test-slurm config 2"

# The pid in FILE if that process is alive and is NAME (pids get reused).
sl_alive() {
  local pid
  pid=$(cat "$1" 2>/dev/null) || return 1
  [ -n "$pid" ] && [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$2" ] && echo "$pid"
}

sl_kill() {
  local pid f name
  for f in slurmd.pid:slurmd slurmctld.pid:slurmctld munge/munged.pid:munged; do
    name=${f#*:}
    pid=$(sl_alive "$sl_dir/${f%%:*}" "$name") || continue
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 1 50); do [ -d "/proc/$pid" ] || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  done
}

sl_stop() { sl_kill; rm -rf "$sl_dir"; }

sl_node_ok() {
  local st
  st=$(SLURM_CONF=$sl_conf timeout 10 sinfo -h -o %T 2>/dev/null | head -n 1) || return 1
  case $st in idle|mixed|allocated|completing) return 0;; *) return 1;; esac
}

sl_skip() {
  say "Slurm not started: $1 (the Slurm tests skip)"
  echo "export LMEE_TEST_SLURM_SKIP=$(printf %q "$1")"
}

sl_start() {
  if ! is_root; then
    sl_skip "not root: a private slurmctld/slurmd needs root"
    return 0
  fi
  if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
      || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    say "installing Debian's slurm-wlm and munge"
    if ! apt_install slurm-wlm slurm-client munge; then
      sl_skip "apt-get install slurm-wlm munge failed"
      return 0
    fi
  fi
  if grep -qx "# $sl_conf_id" "$sl_conf" 2>/dev/null \
      && sl_alive "$sl_dir/slurmctld.pid" slurmctld >/dev/null \
      && sl_alive "$sl_dir/slurmd.pid" slurmd >/dev/null \
      && sl_alive "$sl_dir/munge/munged.pid" munged >/dev/null && sl_node_ok; then
    say "reusing the running Slurm in $sl_dir"
  else
    sl_stop
    if ! sl_fresh; then
      sl_kill
      sl_skip "slurmctld/slurmd did not come up (logs in $sl_dir/log)"
      return 0
    fi
  fi
  echo "export SLURM_CONF=$sl_conf"
  echo "export LMEE_TEST_SLURM=1"
  echo "export LMEE_TEST_SLURM_DIR=$sl_dir"
}

# Configure and start munged, slurmctld, slurmd from nothing. Returns 1 if the node is not up.
sl_fresh() {
  local port=$sl_port dir=$sl_dir node host
  for _ in $(seq 1 50); do
    port_busy "$port" || port_busy $((port + 1)) || break
    port=$((port + 2))
  done
  if port_busy "$port" || port_busy $((port + 1)); then
    say "no free ports near $sl_port"
    return 1
  fi
  mkdir -p "$dir"/{state,spool,log} "$dir/munge"
  chmod 755 "$dir"
  # munged checks its files: key 0600 and owned by munge; socket folder searchable by all.
  chown munge:munge "$dir/munge"
  chmod 711 "$dir/munge"
  dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
  chown munge:munge "$dir/munge/munge.key"
  chmod 600 "$dir/munge/munge.key"
  runuser -u munge -- munged --socket="$dir/munge/munge.socket" --key-file="$dir/munge/munge.key" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" \
    --seed-file="$dir/munge/munged.seed" --origin=127.0.0.1 >&2 || return 1

  # The node as slurmd sees it (name = short host name, CPUs, sockets, cores, memory).
  node=$(slurmd -C | grep '^NodeName=') || return 1
  host=$(sed -E 's/^NodeName=([^ ]+).*/\1/' <<< "$node")
  cat > "$sl_conf" <<CONF
# Private single-node Slurm of the lmee_hpc tests (scripts/test-services.sh). Works with Slurm
# 22.05 (Debian 12) and 24.11 (Debian 13).
# $sl_conf_id
ClusterName=lmeetest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
# No cgroups (containers, chroots): tasks are tracked by process group. (proctrack/linuxproc
# of Slurm 24.11 cannot find the tasks there, so a task that ignores SIGTERM is never killed.)
ProctrackType=proctrack/pgid
TaskPlugin=task/none
# Open MPI's direct launch (mpi4py in each srun task) needs PMIx.
MpiDefault=pmix
# Cores are the consumable: several 1-CPU jobs share the node; memory is not tracked.
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
# SIGTERM, then SIGKILL 2 s later (clusters: 30 s or more), so kill tests stay short.
KillWait=2
# Finished jobs stay visible to squeue for 5 minutes.
MinJobAge=300
InactiveLimit=0
SlurmctldTimeout=30
SlurmdTimeout=30
# No slurmdbd: finished jobs' states are in the job completion log; sacct --completion reads it.
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/log/jobcomp.txt
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
  # Slurm 24.05+ always initialises a cgroup plugin in slurmd; without a cgroup file system (a
  # chroot or container) it must be told not to. Older releases do not know the value and do not
  # need it (no cgroup plugin is configured above).
  local ver
  ver=$(slurmctld -V | grep -oE '[0-9]+\.[0-9]+' | head -n 1)
  if [ "$(printf '%s\n' "$ver" 24.05 | sort -V | head -n 1)" = 24.05 ]; then
    echo "CgroupPlugin=disabled" > "$dir/cgroup.conf"
  fi
  say "starting $(slurmctld -V) on 127.0.0.1:$port (node $host)"
  slurmctld -f "$sl_conf" -i >&2 || return 1
  slurmd -f "$sl_conf" >&2 || return 1
  for _ in $(seq 1 100); do
    sl_node_ok && return 0
    sleep 0.2
  done
  say "node not up; slurmctld log:"; tail -n 20 "$dir/log/slurmctld.log" >&2 || true
  say "slurmd log:"; tail -n 20 "$dir/log/slurmd.log" >&2 || true
  return 1
}

# ------------------------------------------------------------------------------------------------

case "${1:-}" in
  --stop)
    pg_stop
    sl_stop
    ;;
  --slurm)
    sl_start
    ;;
  "")
    pg_start
    sl_start
    ;;
  *)
    say "unknown option $1 (--slurm, --stop)"
    exit 2
    ;;
esac
