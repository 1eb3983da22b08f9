# shellcheck shell=bash
# Shared by slurm-up.sh and slurm-down.sh (sourced, not run).

# A pid file's process is alive and is the named program (not a reused pid).
alive() {
    local pidfile=$1 name=$2 pid
    [[ -s $pidfile ]] || return 1
    pid=$(<"$pidfile")
    [[ -r /proc/$pid/comm && $(<"/proc/$pid/comm") == "$name" ]]
}
