#!/usr/bin/env bash
# Stop the private Slurm cluster started by scripts/slurm-up.sh (tests/suite/slurm.rs runs it when it
# started the cluster itself).
#
#   scripts/slurm-down.sh            stop it; keep $POLYDEM_SLURM_DIR (logs, jobcomp.txt, state)
#   scripts/slurm-down.sh --clean    stop it and delete that folder (next up starts afresh)
#
# Environment: POLYDEM_SLURM_DIR [/tmp/polydem-slurm], as for slurm-up.sh.
#
# Idempotent: stopping a stopped cluster does nothing and succeeds. Jobs still queued or running
# are cancelled first: slurmstepd outlives slurmd, so a job left running would keep loading the
# cores (and disturb benchmarks) after the cluster is "down". munged is stopped only if
# slurm-up.sh started it; a munged that was already running belongs to someone else.
set -euo pipefail

dir=${POLYDEM_SLURM_DIR:-/tmp/polydem-slurm}
clean=false
case ${1:-} in
    '') ;;
    --clean) clean=true ;;
    *) echo "usage: $0 [--clean]" >&2; exit 2 ;;
esac

say() { printf 'slurm-down: %s\n' "$*" >&2; }

# shellcheck source=scripts/slurm-common.sh
source "$(dirname "${BASH_SOURCE[0]}")/slurm-common.sh"

# TERM, then KILL after 10 s: slurmctld saves its state on TERM, which takes a moment.
stop() {
    local pidfile=$1 name=$2 pid
    alive "$pidfile" "$name" || return 0
    pid=$(<"$pidfile")
    say "stopping $name (pid $pid)"
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 100); do alive "$pidfile" "$name" || return 0; sleep 0.1; done
    say "$name ignored SIGTERM for 10 s: killing it"
    kill -KILL "$pid" 2>/dev/null || true
}

conf=$dir/etc/slurm.conf
if [[ -f $conf ]] && alive "$dir/run/slurmctld.pid" slurmctld; then
    export SLURM_CONF=$conf
    mapfile -t jobs < <(squeue -h -o '%A' 2>/dev/null || true)
    if (( ${#jobs[@]} > 0 )); then
        say "cancelling jobs: ${jobs[*]}"
        scancel --full "${jobs[@]}" 2>/dev/null || true
        # Wait for them to be gone (SIGTERM, KillWait, SIGKILL), while slurmd can still do it.
        for _ in $(seq 150); do
            [[ -z $(squeue -h -t running,completing -o '%A' 2>/dev/null) ]] && break
            sleep 0.1
        done
    fi
fi

stop "$dir/run/slurmd.pid" slurmd
stop "$dir/run/slurmctld.pid" slurmctld

if [[ -f $dir/run/munged.ours ]]; then
    if munge -n >/dev/null 2>&1; then
        say "stopping munged"
        runuser -u munge -- /usr/sbin/munged --stop >&2 || true
    fi
    rm -f "$dir/run/munged.ours"
fi

if $clean && [[ -d $dir ]]; then
    # Guard against an empty or odd POLYDEM_SLURM_DIR deleting something else.
    [[ -f $conf && $dir != / ]] || { say "not removing $dir: no slurm.conf in it"; exit 0; }
    say "removing $dir"
    rm -rf -- "$dir"
elif [[ -d $dir ]]; then
    say "stopped; logs in $dir/log, finished jobs in $dir/jobcomp.txt"
fi
