#!/usr/bin/env bash
# A single-node Slurm cluster on 127.0.0.1 for the tests that submit real jobs (`mrl sweep
# --slurm`, sim/tests/sweep_slurm_cluster.rs).
#
#   bash .ci/slurm.sh start    install slurm-wlm and munge if missing, start munged,
#                              slurmctld and slurmd, wait until the node is idle
#   bash .ci/slurm.sh status   which daemons run, and what sinfo says
#   bash .ci/slurm.sh stop     cancel the cluster's jobs, stop the three daemons
#
# Everything lives under ${MRL_SLURM_DIR:-/tmp/mrl-slurm}: slurm.conf, the munge key and
# socket, the spool and state folders, logs, pid files, and `env`, which exports SLURM_CONF
# for sbatch, squeue and scontrol (`source /tmp/mrl-slurm/env`). Nothing under /etc is read
# or written, and no daemon other than the three this script started is touched: `stop`
# signals exactly the pids in its pid files, and only while they still name the program
# that wrote them. `start` on a running cluster and `stop` on a stopped one succeed.
#
# The node is this machine (`hostname -s`, reached at 127.0.0.1) with all its CPUs and 90 %
# of its memory; cores are the consumable (select/cons_tres, CR_Core), so array tasks share
# the node one core each by default. No cgroups (proctrack/linuxproc, task/none) and no
# accounting database, so `sacct` does not work here: finished jobs are seen through
# `scontrol show job` for MinJobAge (300 s) after they end. The daemons run as root.
# MRL_SLURM_PORT (6817) sets slurmctld's port, slurmd takes the next one.
set -euo pipefail

dir="${MRL_SLURM_DIR:-/tmp/mrl-slurm}"
ctld_port="${MRL_SLURM_PORT:-6817}"
slurmd_port=$((ctld_port + 1))
node="$(hostname -s)"
conf="$dir/slurm.conf"
munge_socket="$dir/munge/munge.socket"
# The daemons in start order; `stop` goes through them backwards.
daemons=(munged slurmctld slurmd)

pid_file() { echo "$dir/run/$1.pid"; }

# The pid of daemon $1 when its pid file names a live process of that program, else nothing.
live_pid() {
    local file pid comm
    file="$(pid_file "$1")"
    [[ -s "$file" ]] || return 1
    pid="$(tr -dc '0-9' <"$file")"
    [[ -n "$pid" ]] || return 1
    comm="$(cat "/proc/$pid/comm" 2>/dev/null)" || return 1
    [[ "$comm" == "$1" ]] || return 1
    echo "$pid"
}

install_packages() {
    local missing=0 program
    for program in munged mungekey slurmctld slurmd sbatch sinfo scontrol squeue scancel; do
        command -v "$program" >/dev/null || missing=1
    done
    ((missing)) || return 0
    echo "== installing slurm-wlm and munge"
    local apt=(apt-get install -y -q --no-install-recommends slurm-wlm munge)
    if ! DEBIAN_FRONTEND=noninteractive "${apt[@]}"; then
        apt-get update -q
        DEBIAN_FRONTEND=noninteractive "${apt[@]}"
    fi
}

write_config() {
    mkdir -p "$dir"/{munge,run,log,spool}
    # munged refuses folders that others can write, and a socket folder others cannot enter.
    chmod 0755 "$dir" "$dir/run" "$dir/log" "$dir/munge"
    if [[ ! -s "$dir/munge/munge.key" ]]; then
        mungekey --create --keyfile="$dir/munge/munge.key"
    fi
    chmod 0400 "$dir/munge/munge.key"
    # A fresh controller state on every start: job ids from 1, no jobs of an earlier run.
    rm -rf "$dir/spool/ctld" "$dir/spool/slurmd"
    mkdir -p "$dir/spool/ctld" "$dir/spool/slurmd"

    local cpus mem_mb
    cpus="$(nproc)"
    mem_mb="$(awk '/^MemTotal:/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)"
    cat >"$conf" <<EOF
# Written by .ci/slurm.sh: a single-node loopback cluster for mrl's tests.
ClusterName=mrl
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$munge_socket
StateSaveLocation=$dir/spool/ctld
SlurmdSpoolDir=$dir/spool/slurmd
SlurmctldPidFile=$(pid_file slurmctld)
SlurmdPidFile=$(pid_file slurmd)
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
# Schedule on every submit and job end, not at most every 3 s (the default): a trivial job
# then ends about 1 s after its submission, not 3.
SchedulerParameters=batch_sched_delay=0
NodeName=$node NodeHostname=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
    echo "export SLURM_CONF=$conf" >"$dir/env"
}

# Waits up to $2 seconds for daemon $1's pid file to name a live process.
wait_pid() {
    local waited=0
    until live_pid "$1" >/dev/null; do
        if ((waited >= $2 * 10)); then
            echo "$1 did not start; the end of its log:" >&2
            tail -n 20 "$dir/log/$1.log" >&2 || true
            return 1
        fi
        sleep 0.1
        waited=$((waited + 1))
    done
}

# Waits up to $1 seconds until sinfo shows the node idle.
wait_idle() {
    local state="" waited=0
    while ((waited < $1 * 2)); do
        state="$(SLURM_CONF="$conf" sinfo -h -n "$node" -o %T 2>/dev/null || true)"
        [[ "$state" == idle ]] && return 0
        sleep 0.5
        waited=$((waited + 1))
    done
    echo "the node is '$state', not idle, after $1 s; the ends of the logs:" >&2
    tail -n 20 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" >&2 || true
    return 1
}

usage_hint() {
    echo "Slurm cluster '$node' up (config $conf). To use it:"
    echo "  source $dir/env    # export SLURM_CONF=$conf"
    echo "  sbatch --wrap hostname; squeue; sinfo"
    echo "Stop it with: bash .ci/slurm.sh stop"
}

start() {
    local name running=0
    for name in "${daemons[@]}"; do
        live_pid "$name" >/dev/null && running=$((running + 1))
    done
    if ((running == ${#daemons[@]})); then
        echo "Slurm cluster already running."
        usage_hint
        return 0
    fi
    if ((running > 0)); then
        echo "Slurm cluster partly running; restarting it."
        stop
    fi
    install_packages
    write_config
    # Each daemon forks into the background and writes its pid file; `9>&-` keeps the lock
    # (fd 9) out of them, or it would be held until they stop.
    munged --key-file="$dir/munge/munge.key" --socket="$munge_socket" \
        --pid-file="$(pid_file munged)" --log-file="$dir/log/munged.log" \
        --seed-file="$dir/munge/munged.seed" 9>&-
    wait_pid munged 10
    slurmctld -f "$conf" 9>&-
    wait_pid slurmctld 30
    slurmd -f "$conf" -N "$node" 9>&-
    wait_pid slurmd 30
    if ! wait_idle 60; then
        stop
        return 1
    fi
    usage_hint
}

stop() {
    local jobs i name pid waited
    if live_pid slurmctld >/dev/null; then
        # Jobs still running would leave their slurmstepd behind once slurmd is gone.
        jobs="$(SLURM_CONF="$conf" squeue -h -o %A 2>/dev/null || true)"
        if [[ -n "$jobs" ]]; then
            # shellcheck disable=SC2086 # one job id a word
            SLURM_CONF="$conf" scancel $jobs || true
            sleep 1
        fi
    fi
    for ((i = ${#daemons[@]} - 1; i >= 0; i--)); do
        name="${daemons[i]}"
        if pid="$(live_pid "$name")"; then
            kill -TERM "$pid" 2>/dev/null || true
            waited=0
            while [[ -d "/proc/$pid" ]] && ((waited < 100)); do
                sleep 0.1
                waited=$((waited + 1))
            done
            if [[ -d "/proc/$pid" ]]; then
                echo "$name (pid $pid) ignored SIGTERM for 10 s; killing it."
                kill -KILL "$pid" 2>/dev/null || true
            fi
            echo "stopped $name (pid $pid)"
        fi
        rm -f "$(pid_file "$name")"
    done
}

status() {
    local name pid up=0
    for name in "${daemons[@]}"; do
        if pid="$(live_pid "$name")"; then
            echo "$name: running, pid $pid"
            up=$((up + 1))
        else
            echo "$name: not running"
        fi
    done
    if ((up == ${#daemons[@]})); then
        SLURM_CONF="$conf" sinfo
        return 0
    fi
    return 1
}

case "${1:-}" in
start | stop | status)
    mkdir -p "$dir"
    # One start or stop at a time per cluster folder.
    exec 9>"$dir/.lock"
    flock 9
    "$1"
    ;;
*)
    echo "usage: bash .ci/slurm.sh start|status|stop" >&2
    exit 2
    ;;
esac
