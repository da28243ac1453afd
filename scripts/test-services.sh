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
#   bash scripts/test-services.sh --stop    # stop the cluster and delete its data
set -euo pipefail
port=${LMEE_TEST_PG_PORT:-55432}
dir=${LMEE_TEST_PG_DIR:-/tmp/lmee-test-pg}
pw=lmee_test
say() { echo "test-services: $*" >&2; }

pg_bin() { ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1 || true; }

if [ "${1:-}" = "--stop" ]; then
  bin=$(pg_bin)
  if [ -n "$bin" ] && [ -d "$dir/data" ]; then
    runuser -u postgres -- "$bin/pg_ctl" -D "$dir/data" -m fast stop >&2 || true
  fi
  rm -rf "$dir"
  exit 0
fi

if [ -n "${LMEE_TEST_PG_URL:-}" ]; then
  say "using the given LMEE_TEST_PG_URL"
  exit 0
fi
if [ "$(id -u)" != 0 ]; then
  say "not root: PostgreSQL not started (its tests skip; set LMEE_TEST_PG_URL to use a server)"
  exit 0
fi

bin=$(pg_bin)
if [ -z "$bin" ] || [ ! -x "$bin/initdb" ]; then
  say "installing Debian's postgresql"
  export DEBIAN_FRONTEND=noninteractive
  # We run our own cluster: do not let the package create and start 'main'.
  mkdir -p /etc/postgresql-common
  [ -e /etc/postgresql-common/createcluster.conf ] || \
    echo "create_main_cluster = false" > /etc/postgresql-common/createcluster.conf
  apt-get update -qq >&2
  apt-get install -y -qq --no-install-recommends -o Dpkg::Options::=--force-confold \
    postgresql >&2
  bin=$(pg_bin)
fi
[ -x "$bin/initdb" ] || { say "no initdb under /usr/lib/postgresql"; exit 1; }
as_pg() { runuser -u postgres -- "$@"; }

port_busy() { (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }

if as_pg "$bin/pg_ctl" -D "$dir/data" status >/dev/null 2>&1; then
  port=$(cat "$dir/port" 2>/dev/null || echo "$port")
else
  rm -rf "$dir"
  # Another server (or another test root sharing this network) may hold the port: take the next.
  for _ in $(seq 1 50); do port_busy "$port" || break; port=$((port + 1)); done
  port_busy "$port" && { say "no free port near $port"; exit 1; }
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
  psql_pg -c "CREATE ROLE lmee_test LOGIN PASSWORD '$pw'" >&2
fi
if [ "$(psql_pg -c "SELECT 1 FROM pg_database WHERE datname = 'lmee_test'")" != 1 ]; then
  psql_pg -c "CREATE DATABASE lmee_test OWNER lmee_test" >&2
fi
say "PostgreSQL on 127.0.0.1:$port, database lmee_test"
echo "export LMEE_TEST_PG_URL=postgresql+psycopg://lmee_test:$pw@127.0.0.1:$port/lmee_test"
