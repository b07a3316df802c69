#!/usr/bin/env bash
# A throwaway PostgreSQL server from Debian's packages for shared Optuna studies: its own cluster in
# $POSTGRES_LOCAL_DIR (default /tmp/bayesdrive-postgres), on 127.0.0.1:$POSTGRES_LOCAL_PORT (default 5433),
# with a role and database `bayesdrive`. `start` prints the storage URL:
#   hydra.sweeper.storage=postgresql+psycopg://bayesdrive:bayesdrive@127.0.0.1:5433/bayesdrive
#   scripts/postgres-local.sh start|stop|status|url
# start and stop are idempotent; when the server cannot start, one line says what is missing, exit 1.
set -euo pipefail
cd /  # the server runs as postgres, which may not enter the caller's directory

DIR=${POSTGRES_LOCAL_DIR:-/tmp/bayesdrive-postgres}
PORT=${POSTGRES_LOCAL_PORT:-5433}
URL="postgresql+psycopg://bayesdrive:bayesdrive@127.0.0.1:$PORT/bayesdrive"

die() {
    echo "postgres-local: $*" >&2
    exit 1
}

bindir() {
    local found
    found=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n1)
    [ -n "$found" ] || die "missing PostgreSQL server: apt-get install -y postgresql"
    echo "$found"
}

as_postgres() { runuser -u postgres -- "$@"; }

check_requirements() {
    [ "$(id -u)" = 0 ] || die "must run as root (the server runs as the postgres user)"
    id postgres >/dev/null 2>&1 || die "missing user postgres: apt-get install -y postgresql"
}

init_cluster() {
    local bin=$1
    mkdir -p "$DIR"
    chown postgres:postgres "$DIR"
    as_postgres "$bin/initdb" -D "$DIR/data" -U postgres -A trust --no-sync -E UTF8 >"$DIR/initdb.log" ||
        die "initdb failed (see $DIR/initdb.log)"
}

psql_cmd() { as_postgres psql -h "$DIR" -p "$PORT" -U postgres -v ON_ERROR_STOP=1 -qtAc "$1"; }

create_database() {
    if [ "$(psql_cmd "SELECT 1 FROM pg_roles WHERE rolname='bayesdrive'")" != 1 ]; then
        psql_cmd "CREATE ROLE bayesdrive LOGIN PASSWORD 'bayesdrive'"
    fi
    if [ "$(psql_cmd "SELECT 1 FROM pg_database WHERE datname='bayesdrive'")" != 1 ]; then
        psql_cmd "CREATE DATABASE bayesdrive OWNER bayesdrive"
    fi
}

is_up() { [ -f "$DIR/data/postmaster.pid" ] && as_postgres "$(bindir)/pg_ctl" -D "$DIR/data" status >/dev/null 2>&1; }

start() {
    check_requirements
    local bin
    bin=$(bindir)
    [ -f "$DIR/data/PG_VERSION" ] || init_cluster "$bin"
    if ! is_up; then
        as_postgres "$bin/pg_ctl" -D "$DIR/data" -l "$DIR/server.log" -w -t 60 \
            -o "-c listen_addresses=127.0.0.1 -p $PORT -k $DIR -c fsync=off -c max_connections=200" start \
            >/dev/null || die "server did not start (see $DIR/server.log)"
    fi
    create_database
    echo "postgres-local: up; storage $URL"
}

stop() {
    if [ -f "$DIR/data/PG_VERSION" ] && is_up; then
        as_postgres "$(bindir)/pg_ctl" -D "$DIR/data" -m fast -w stop >/dev/null
    fi
    rm -rf "$DIR"
    echo "postgres-local: stopped"
}

status() {
    if is_up; then
        echo "postgres-local: up; storage $URL"
    else
        echo "postgres-local: down"
        exit 3
    fi
}

case "${1:-}" in
start) start ;;
stop) stop ;;
status) status ;;
url) echo "$URL" ;;
*) die "usage: $0 start|stop|status|url" ;;
esac
