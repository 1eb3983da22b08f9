#!/usr/bin/env bash
# Start a private single-node Slurm cluster (Debian 12, Slurm 22.05) for trying the batch job
# runner against a real scheduler, and for the Slurm tests (tests/suite/slurm.rs), which run it once
# per test binary and stop the cluster again when they started it (starting it is idempotent and
# the first start installs the packages). Needs root and apt-get.
#
#   scripts/slurm-up.sh                         then, to point the clients at it:
#   eval "$(scripts/slurm-up.sh | tail -1)"     (the last line is `export SLURM_CONF=...`)
#
# Environment:
#   POLYDEM_SLURM_DIR      private folder for config, state, spool and logs [/tmp/polydem-slurm]
#   POLYDEM_SLURM_TIMEOUT  seconds to wait for the node to accept jobs [60]
#   POLYDEM_SLURM_PROCTRACK  pgid or linuxproc, how slurmd finds a job's processes [pgid]
#                          (see the comment at ProctrackType below)
#
# Idempotent: a second run leaves the one running cluster as it is (it restarts the daemons only
# when the generated slurm.conf changed, e.g. after a change of this script). Stop it with
# scripts/slurm-down.sh. Progress goes to stderr so that stdout's last line is the export.
#
# Why it is written the way it is:
#   - The machine has no systemd and policy-rc.d forbids package scripts to start services, so
#     munged, slurmctld and slurmd are started by hand, the daemons with `-f` on our own config.
#   - Everything Slurm writes goes below the private folder, so nothing in /etc/slurm or
#     /var/spool is touched and the folder holds every log needed to debug a failure.
#   - There is no slurmdbd: accounting is off and finished jobs are recorded by jobcomp/filetxt
#     (one line per job in $dir/jobcomp.txt); `sacct` does not work.
set -euo pipefail

dir=${POLYDEM_SLURM_DIR:-/tmp/polydem-slurm}
limit=${POLYDEM_SLURM_TIMEOUT:-60}
proctrack=${POLYDEM_SLURM_PROCTRACK:-pgid}
conf=$dir/etc/slurm.conf

say() { printf 'slurm-up: %s\n' "$*" >&2; }

die() {
    say "ERROR: $*"
    local log
    for log in "$dir"/log/slurmctld.log "$dir"/log/slurmd.log "$dir"/log/munged.log; do
        [[ -f $log ]] || continue
        printf '\n==> %s (last 25 lines) <==\n' "$log" >&2
        tail -n 25 "$log" >&2
    done
    exit 1
}

[[ $(id -u) -eq 0 ]] || { say "ERROR: must run as root (slurmd and munged setup need it)"; exit 1; }

# --- packages ---------------------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
    || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    say "installing slurmctld slurmd slurm-client munge"
    # --no-install-recommends keeps out mailers, MPI and the X stack the packages recommend.
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        slurmctld slurmd slurm-client munge >&2 \
        || { apt-get update >&2 && DEBIAN_FRONTEND=noninteractive apt-get install -y \
            --no-install-recommends slurmctld slurmd slurm-client munge >&2; }
fi

mkdir -p "$dir"/etc "$dir"/state "$dir"/spool "$dir"/log "$dir"/run

# --- munge: every Slurm RPC is authenticated by it ----------------------------------------------
munge_ok() { munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }

if ! munge_ok; then
    if [[ ! -s /etc/munge/munge.key ]]; then
        say "creating /etc/munge/munge.key"
        install -d -o munge -g munge -m 0700 /etc/munge
        if ! mungekey --create --keyfile=/etc/munge/munge.key >&2 2>/dev/null; then
            dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
        fi
    fi
    # munged refuses a key (or dirs) that others can read or write.
    chown munge:munge /etc/munge/munge.key
    chmod 0400 /etc/munge/munge.key
    install -d -o munge -g munge -m 0755 /run/munge
    install -d -o munge -g munge -m 0700 /var/lib/munge /var/log/munge
    # munged runs as munge and opens its log itself: give it the file in our log folder.
    install -o munge -g munge -m 0640 /dev/null "$dir/log/munged.log"
    say "starting munged"
    # A stale socket or pid file from a killed munged makes it refuse to start; --force
    # takes them over (it still refuses if a live munged holds the socket).
    runuser -u munge -- /usr/sbin/munged --force --log-file="$dir/log/munged.log" >&2 \
        || die "munged did not start"
    # Remember that we started it, so that slurm-down.sh stops it, and only then.
    touch "$dir/run/munged.ours"
    for _ in $(seq 50); do munge_ok && break; sleep 0.1; done
    munge_ok || die "munge -n | unmunge fails"
fi

# --- slurm.conf ---------------------------------------------------------------------------------
host=$(hostname -s)
# The node line as slurmd sees this machine (CPUs, sockets, cores, memory); its second line
# (UpTime=...) is not a config line.
nodeline=$(slurmd -C | head -n 1)
[[ $nodeline == NodeName=* ]] || die "unexpected \`slurmd -C\` output: $nodeline"
# RealMemory can drift by a few MB between boots; round it down to 256 MB so that the config (and
# so the idempotency check below) stays stable and the node is never drained for having less
# memory than configured.
if [[ $nodeline =~ RealMemory=([0-9]+) ]]; then
    mem=${BASH_REMATCH[1]}
    nodeline=${nodeline/RealMemory=$mem/RealMemory=$(( mem / 256 * 256 ))}
fi

newconf=$(cat <<EOF
# Generated by scripts/slurm-up.sh; edits are lost on its next run.
ClusterName=polydem
SlurmctldHost=$host
# Root runs both daemons and the jobs: one private node, no users to separate.
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
# No cgroups without systemd's delegation here, so track job processes by process group: with
# proctrack/linuxproc (by parent pid) a child whose batch shell died (e.g. of an untrapped
# SIGUSR1) or that was left in the background was reparented to init and ran on after the job
# ended; with pgid it is killed at the end of the job. The price: a cancelled or requeued job
# stays COMPLETING ~3.7 s (linuxproc: 0.1 s). Bind no tasks to cores.
ProctrackType=proctrack/$proctrack
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SwitchType=switch/none
# Give out single cores, so that N one-cpu jobs run side by side on N cores.
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
# Without a short backfill interval a freed core waits up to ~30 s for the next pending job.
SchedulerParameters=bf_interval=1
# Let jobs submitted with --requeue (and scontrol requeue) come back, and a node that was down
# (e.g. slurmd restarted) return to service by itself.
JobRequeue=1
ReturnToService=2
# SIGTERM to SIGKILL grace for cancelled and timed-out jobs: short, the runner checkpoints fast.
KillWait=5
# Forget finished jobs after 5 min (squeue/scontrol stop showing them); jobcomp.txt keeps them.
MinJobAge=300
# An srun step whose task fails is not killed as a whole (the default; said so explicitly).
KillOnBadExit=0
# Reject at submission (sbatch exits 1 with a message) a job that can never run here, e.g. more
# cpus or nodes than exist, instead of letting it pend forever (Reason=PartitionConfig).
EnforcePartLimits=ALL
MailProg=/bin/true
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/jobcomp.txt
$nodeline State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
)

# shellcheck source=scripts/slurm-common.sh
source "$(dirname "${BASH_SOURCE[0]}")/slurm-common.sh"

stop() {
    local pidfile=$1 name=$2
    alive "$pidfile" "$name" || return 0
    kill "$(<"$pidfile")" 2>/dev/null || true
    for _ in $(seq 100); do alive "$pidfile" "$name" || return 0; sleep 0.1; done
    kill -KILL "$(<"$pidfile")" 2>/dev/null || true
}

if [[ ! -f $conf || $(<"$conf") != "$newconf" ]]; then
    if alive "$dir/run/slurmctld.pid" slurmctld || alive "$dir/run/slurmd.pid" slurmd; then
        say "slurm.conf changed: restarting the daemons"
        stop "$dir/run/slurmd.pid" slurmd
        stop "$dir/run/slurmctld.pid" slurmctld
    fi
    printf '%s\n' "$newconf" >"$conf"
fi
export SLURM_CONF=$conf

# --- daemons ------------------------------------------------------------------------------------
# A port already taken (say by a cluster started from another POLYDEM_SLURM_DIR) would let our
# daemon die while sinfo and srun quietly talk to the other one.
port_taken() { (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
if ! alive "$dir/run/slurmctld.pid" slurmctld; then
    say "starting slurmctld"
    # A pid file left by a killed daemon would name a dead (or reused) pid below.
    rm -f "$dir/run/slurmctld.pid"
    ! port_taken 6817 || die "port 6817 is taken: is another slurmctld running?"
    # Without -c it recovers the saved state (jobs, node states) of the previous run.
    slurmctld -f "$conf" >&2 || die "slurmctld did not start"
fi
if ! alive "$dir/run/slurmd.pid" slurmd; then
    say "starting slurmd"
    rm -f "$dir/run/slurmd.pid"
    ! port_taken 6818 || die "port 6818 is taken: is another slurmd running?"
    slurmd -f "$conf" >&2 || die "slurmd did not start"
fi

# --- wait until the node takes jobs -------------------------------------------------------------
deadline=$(( SECONDS + limit ))
node=${nodeline#NodeName=}
node=${node%% *}
state=
while (( SECONDS < deadline )); do
    # Both daemons fork before they bind their ports, so a failure shows only now: a pid file
    # naming a dead process (the file appears a moment after the fork).
    for d in slurmctld slurmd; do
        [[ ! -s $dir/run/$d.pid ]] || alive "$dir/run/$d.pid" $d || die "$d exited (see its log)"
    done
    state=$(sinfo -h -n "$node" -o '%t' 2>/dev/null || true)
    case $state in
        idle|mix|alloc) break ;;
        # Drained or down from an earlier life (e.g. killed mid-job): it is ours, take it back.
        drain*|down|down\*) [[ $state == *\* ]] \
            || scontrol update nodename="$node" state=resume 2>/dev/null || true ;;
    esac
    sleep 0.5
done
[[ $state == idle || $state == mix || $state == alloc ]] \
    || die "node $node not idle after ${limit}s (sinfo state: '${state:-none}')"

# The node can show idle before slurmd can launch anything: prove it with a real job. (Not when
# every core is busy: the test would queue behind the running jobs, which prove it already.)
if [[ $state != alloc ]]; then
    left=$(( deadline - SECONDS )); (( left > 1 )) || left=2
    timeout "$left" srun -N1 -n1 -t 1 --quiet true >&2 \
        || die "test job \`srun -N1 true\` failed or took over ${limit}s"
fi

for d in slurmctld slurmd; do
    alive "$dir/run/$d.pid" $d || die "$d exited (see its log)"
done
say "cluster up: node $node $(sinfo -h -n "$node" -o '%t, %c cpus'), logs in $dir/log"
echo "export SLURM_CONF=$conf"
