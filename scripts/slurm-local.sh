#!/usr/bin/env bash
# A single-node SLURM cluster on this machine, from Debian's slurm-wlm and munge packages:
# munged, slurmctld and slurmd on localhost with this machine's cores and memory, one partition `debug`,
# config and state in $SLURM_LOCAL_DIR (default /tmp/bayesdrive-slurm). Clients find it through
# SLURM_CONF=$SLURM_LOCAL_DIR/slurm.conf (printed by `start` and `status`).
#   scripts/slurm-local.sh start|stop|status
# start and stop are idempotent; when the cluster cannot start, one line says what is missing, exit 1.
set -euo pipefail

DIR=${SLURM_LOCAL_DIR:-/tmp/bayesdrive-slurm}
CONF=$DIR/slurm.conf
export SLURM_CONF=$CONF

die() {
    echo "slurm-local: $*" >&2
    exit 1
}

check_requirements() {
    [ "$(id -u)" = 0 ] || die "must run as root (slurmd launches jobs as their users)"
    local missing=""
    for bin in munged slurmctld slurmd sbatch scontrol; do
        command -v "$bin" >/dev/null || missing="$missing $bin"
    done
    [ -z "$missing" ] || die "missing$missing: apt-get install -y slurm-wlm munge"
    [ -r /etc/munge/munge.key ] || die "missing /etc/munge/munge.key: apt-get install --reinstall munge"
}

write_conf() {
    mkdir -p "$DIR/state" "$DIR/spool" "$DIR/log"
    local node
    node=$(slurmd -C | head -n1) # NodeName=<host> CPUs=... RealMemory=... of this machine
    cat >"$CONF" <<EOF
ClusterName=bayesdrive
SlurmctldHost=$(hostname -s)(127.0.0.1)
AuthType=auth/munge
AuthInfo=cred_expire=10
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=2
MinJobAge=600
KillWait=10
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
}

running() { pgrep -F "$1" >/dev/null 2>&1; }

start_munge() {
    if munge -n </dev/null 2>/dev/null | unmunge >/dev/null 2>&1; then
        return
    fi
    mkdir -p /run/munge /var/log/munge /var/lib/munge
    chown munge:munge /run/munge /var/log/munge /var/lib/munge
    runuser -u munge -- munged || die "munged did not start (see /var/log/munge/munged.log)"
}

wait_idle() {
    for _ in $(seq 60); do
        if sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then
            return
        fi
        sleep 1
    done
    die "node did not come up in 60 s (see $DIR/log/slurmctld.log and slurmd.log)"
}

start() {
    check_requirements
    [ -f "$CONF" ] || write_conf
    start_munge
    running "$DIR/slurmctld.pid" || slurmctld || die "slurmctld did not start (see $DIR/log/slurmctld.log)"
    running "$DIR/slurmd.pid" || slurmd || die "slurmd did not start (see $DIR/log/slurmd.log)"
    wait_idle
    scontrol update nodename="$(hostname -s)" state=resume >/dev/null 2>&1 || true
    echo "slurm-local: up; export SLURM_CONF=$CONF"
}

stop_daemon() {
    local pidfile=$1
    running "$pidfile" || return 0
    kill "$(cat "$pidfile")"
    for _ in $(seq 30); do
        running "$pidfile" || return 0
        sleep 0.5
    done
    kill -9 "$(cat "$pidfile")" 2>/dev/null || true
}

stop() {
    [ -f "$CONF" ] && command -v scancel >/dev/null && scancel --full --quiet -u root 2>/dev/null || true
    stop_daemon "$DIR/slurmd.pid"
    stop_daemon "$DIR/slurmctld.pid"
    rm -rf "$DIR"
    echo "slurm-local: stopped"
}

status() {
    if running "$DIR/slurmctld.pid" && running "$DIR/slurmd.pid"; then
        echo "slurm-local: up; export SLURM_CONF=$CONF"
        sinfo
    else
        echo "slurm-local: down"
        exit 3
    fi
}

case "${1:-}" in
start) start ;;
stop) stop ;;
status) status ;;
*) die "usage: $0 start|stop|status" ;;
esac
