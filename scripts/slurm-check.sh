#!/usr/bin/env bash
# Checks the Slurm job files in deploy/slurm on a throw-away single-node Slurm cluster on
# this machine (Debian, as root):
#   1. installs Debian's slurm-wlm and munge where missing;
#   2. starts munged, slurmctld and slurmd with a configuration and all state in a
#      temporary folder;
#   3. runs scenarios/paper_sweep.toml as a 4-shard array job (sweep.sbatch) plus the merge
#      job (merge.sbatch, --dependency=afterok) and checks the merged result equals a
#      single-machine `cobot-track sweep` byte for byte;
#   4. runs it again, cancels one array task midway (scancel: it writes its checkpoint)
#      and requeues it (scontrol requeue: it continues with --resume), sends another the
#      time-limit warning of --signal=B:USR1 (it checkpoints and requeues itself), and
#      checks the merged result is still identical;
#   5. submits the merge on an incomplete set of shards and checks it fails naming the
#      missing ones.
# On exit every daemon it started is stopped by its recorded pid and the temporary folder is
# removed.
#
#   bash scripts/slurm-check.sh
#
# Environment: COBOT_TRACK_BIN (default: target/release/cobot-track, built if missing),
# SLURM_CHECK_SAMPLES (default 32), SLURM_CHECK_TIMEOUT (seconds per wait, default 300),
# SLURM_CHECK_PORT (slurmctld's port, default 26817; slurmd uses the next one).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
scenario="$root/scenarios/paper_sweep.toml"
sweep_job="$root/deploy/slurm/sweep.sbatch"
merge_job="$root/deploy/slurm/merge.sbatch"
samples="${SLURM_CHECK_SAMPLES:-32}"
shards=4
timeout="${SLURM_CHECK_TIMEOUT:-300}"
ctld_port="${SLURM_CHECK_PORT:-26817}"
slurmd_port=$((ctld_port + 1))
started=$SECONDS

log() { printf 'slurm-check: %s\n' "$*"; }
die() {
    printf 'slurm-check: FAILED: %s\n' "$*" >&2
    exit 1
}

# --- cleanup: stop what we started, by pid -----------------------------------
tmp=""
munged_pid=""
slurmctld_pid=""
slurmd_pid=""
policy_created=0
jobs_submitted=()

stop_pid() { # NAME PID: SIGTERM, up to 20 s, then SIGKILL; reaps it
    local name=$1 pid=$2 i
    [[ -n $pid ]] || return 0
    if kill -0 "$pid" 2>/dev/null; then
        kill -TERM "$pid" 2>/dev/null
        for ((i = 0; i < 100; i++)); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.2
        done
        if kill -0 "$pid" 2>/dev/null; then
            log "$name (pid $pid) did not stop on SIGTERM; killing it"
            kill -KILL "$pid" 2>/dev/null
        fi
    fi
    wait "$pid" 2>/dev/null || true
}

step_sockets() { # the job steps (slurmstepd) alive on our node: their sockets in our spool
    find "$tmp/spool" -maxdepth 1 -type s -name "${node}_*" 2>/dev/null
}

cleanup() {
    local rc=$? i
    set +eu
    trap - EXIT INT TERM
    if [[ -n $slurmctld_pid ]] && kill -0 "$slurmctld_pid" 2>/dev/null; then
        for j in "${jobs_submitted[@]}"; do scancel "$j" 2>/dev/null; done
        for ((i = 0; i < 150; i++)); do
            [[ -z $(step_sockets) ]] && break
            sleep 0.2
        done
        if [[ -n $(step_sockets) ]]; then # the processes slurmd lists for our jobs
            log "job steps still alive after scancel: $(step_sockets | tr '\n' ' '); killing their processes"
            for p in $(scontrol listpids 2>/dev/null | awk 'NR > 1 { print $1 }'); do
                kill -KILL "$p" 2>/dev/null
            done
            sleep 1
        fi
    fi
    stop_pid slurmd "$slurmd_pid"
    stop_pid slurmctld "$slurmctld_pid"
    stop_pid munged "$munged_pid"
    if ((policy_created)); then rm -f /usr/sbin/policy-rc.d; fi
    if [[ -n $tmp ]]; then rm -rf "$tmp"; fi
    exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

[[ $(id -u) -eq 0 ]] || die "run as root (it installs packages and starts Slurm daemons)"

# --- the binary ---------------------------------------------------------------
if [[ -n ${COBOT_TRACK_BIN:-} ]]; then
    bin=$COBOT_TRACK_BIN
    [[ -x $bin ]] || die "COBOT_TRACK_BIN=$bin is not an executable"
else
    bin="$root/target/release/cobot-track"
    if [[ ! -x $bin ]]; then
        log "building $bin"
        (cd "$root" && cargo build --release)
    fi
fi
bin="$(cd "$(dirname "$bin")" && pwd)/$(basename "$bin")"

# --- packages -------------------------------------------------------------------
missing=()
for pkg in slurm-wlm munge; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
        missing+=("$pkg")
    fi
done
if ((${#missing[@]})); then
    log "installing ${missing[*]}"
    # The packages' own services must not start: this script starts its own daemons.
    if [[ ! -e /usr/sbin/policy-rc.d ]]; then
        printf '#!/bin/sh\nexit 101\n' >/usr/sbin/policy-rc.d
        chmod 755 /usr/sbin/policy-rc.d
        policy_created=1
    fi
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        "${missing[@]}" >/dev/null
    if ((policy_created)); then
        rm -f /usr/sbin/policy-rc.d
        policy_created=0
    fi
fi
for cmd in munged munge unmunge setpriv slurmctld slurmd sbatch sinfo scontrol scancel; do
    command -v "$cmd" >/dev/null || die "$cmd not found after installing slurm-wlm and munge"
done
log "$(slurmctld -V), $(munged --version 2>&1 | head -n 1)"

# --- munge key ------------------------------------------------------------------
key=/etc/munge/munge.key
if [[ ! -s $key ]]; then
    log "creating the munge key $key"
    if command -v mungekey >/dev/null; then
        mungekey --create --keyfile="$key"
    else
        create-munge-key -f
    fi
    chown munge:munge "$key"
    chmod 0400 "$key"
fi

# --- the temporary cluster -------------------------------------------------------
tmp="$(mktemp -d -t cobot-slurm-check.XXXXXX)"
chmod 0755 "$tmp" # munged runs as the munge user and must reach its folder
mkdir -p "$tmp/munge" "$tmp/state" "$tmp/spool" "$tmp/log" "$tmp/run"
chown munge:munge "$tmp/munge"
chmod 0755 "$tmp/munge" # munged wants its socket's folder searchable by all
node="$(hostname -s)"
cpus="$(nproc)"
socket="$tmp/munge/munge.socket.2"

log "starting munged (socket $socket)"
setpriv --reuid=munge --regid=munge --init-groups \
    munged --foreground --socket="$socket" --key-file="$key" \
    --pid-file="$tmp/munge/munged.pid" --seed-file="$tmp/munge/munged.seed" >"$tmp/log/munged.out" 2>&1 &
munged_pid=$!
for ((i = 0; ; i++)); do
    if munge -n -S "$socket" 2>/dev/null | unmunge -S "$socket" >/dev/null 2>&1; then break; fi
    if ! kill -0 "$munged_pid" 2>/dev/null || ((i >= 50)); then
        cat "$tmp/log/munged.out" >&2 || true
        die "munged did not start"
    fi
    sleep 0.2
done

export SLURM_CONF="$tmp/slurm.conf"
cat >"$SLURM_CONF" <<EOF
# Single-node cluster of scripts/slurm-check.sh; everything lives in $tmp.
ClusterName=cobotcheck
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
# cred_expire also delays the restart of a requeued job (by cred_expire + 1 s)
AuthInfo=socket=$socket,cred_expire=5
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/run/slurmctld.pid
SlurmdPidFile=$tmp/run/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=2,bf_interval=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
ReturnToService=2
MailProg=/bin/true
KillWait=10
MinJobAge=900
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=check Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF

log "starting slurmctld and slurmd (config $SLURM_CONF, node $node with $cpus CPUs)"
slurmctld -D -f "$SLURM_CONF" >"$tmp/log/slurmctld.out" 2>&1 &
slurmctld_pid=$!
slurmd -D -f "$SLURM_CONF" >"$tmp/log/slurmd.out" 2>&1 &
slurmd_pid=$!

daemon_logs() { # the end of each daemon's log (its own file, else what it printed)
    local d f
    for d in slurmctld slurmd munged; do
        f="$tmp/log/$d.log"
        [[ -s $f ]] || f="$tmp/log/$d.out"
        if [[ -s $f ]]; then
            echo "----- $f (last 30 lines)"
            tail -n 30 "$f"
        fi
    done >&2
}

for ((i = 0; ; i++)); do
    state="$(sinfo -h -n "$node" -o %t 2>/dev/null || true)"
    [[ $state == idle ]] && break
    if ! kill -0 "$slurmctld_pid" 2>/dev/null || ! kill -0 "$slurmd_pid" 2>/dev/null \
        || ((i >= 150)); then
        daemon_logs
        die "the node did not become idle (state '${state:-none}')"
    fi
    sleep 0.2
done
log "cluster up: munged $munged_pid, slurmctld $slurmctld_pid, slurmd $slurmd_pid"

# --- jobs ---------------------------------------------------------------------------
field() { # KEY LINE: the value of KEY=... in a line of `scontrol -o show job`
    if [[ $2 =~ (^|[[:space:]])$1=([^[:space:]]*) ]]; then printf '%s' "${BASH_REMATCH[2]}"; fi
}

job_lines() { scontrol -o show job "$1" 2>/dev/null || true; }

print_job_logs() { # JOB: every task's state and log
    local line out
    while IFS= read -r line; do
        [[ -n $line ]] || continue
        out="$(field StdOut "$line")"
        echo "----- job $(field JobId "$line") task $(field ArrayTaskId "$line"):" \
            "$(field JobState "$line") reason $(field Reason "$line")" \
            "exit $(field ExitCode "$line"), log $out"
        if [[ -f $out ]]; then tail -n 40 "$out"; fi
    done < <(job_lines "$1") >&2
}

fail_job() { # JOB MESSAGE
    print_job_logs "$1"
    daemon_logs
    die "$2"
}

task_state() { # JOB: the state of a job (or one array task, JOB_I)
    local line
    line="$(job_lines "$1" | head -n 1)"
    field JobState "$line"
}

wait_for() { # JOB: waits until every task is finished; fails unless all COMPLETED
    local job=$1 deadline=$((SECONDS + timeout)) lines line st reason busy bad
    while :; do
        lines="$(job_lines "$job")"
        busy=0
        bad=""
        while IFS= read -r line; do
            [[ -n $line ]] || continue
            st="$(field JobState "$line")"
            reason="$(field Reason "$line")"
            case $st in
            COMPLETED) ;;
            PENDING)
                if [[ $reason == DependencyNeverSatisfied ]]; then
                    bad="$bad $(field JobId "$line"):$reason"
                else
                    busy=1
                fi
                ;;
            RUNNING | CONFIGURING | COMPLETING | REQUEUED | REQUEUE_FED | REQUEUE_HOLD | RESIZING | SUSPENDED | STAGE_OUT | SIGNALING)
                busy=1
                ;;
            *) bad="$bad $(field JobId "$line"):$st" ;;
            esac
        done <<<"$lines"
        [[ -n $lines ]] || bad="job $job unknown to slurmctld"
        [[ -z $bad ]] || fail_job "$job" "job $job:$bad"
        ((busy)) || return 0
        ((SECONDS < deadline)) || fail_job "$job" "job $job not finished after $timeout s"
        sleep 0.5
    done
}

job_id=""
submit_sweep() { # RUN_DIR: submits sweep.sbatch for the 4 shards; sets job_id
    local dir=$1 id
    id="$(sbatch --parsable --chdir="$dir" --array="0-$((shards - 1))" --cpus-per-task=1 \
        --export="ALL,COBOT_TRACK_BIN=$bin,SCENARIO=$scenario,SAMPLES=$samples,SHARDS=$shards,OUT=$dir/shards" \
        "$sweep_job")"
    job_id="${id%%;*}"
    jobs_submitted+=("$job_id")
}

submit_merge() { # RUN_DIR SHARDS_DIR DEPENDENCY: submits merge.sbatch; sets job_id
    local dir=$1 shards_dir=$2 dep=$3 id
    id="$(sbatch --parsable --chdir="$dir" ${dep:+--dependency="$dep"} \
        --export="ALL,COBOT_TRACK_BIN=$bin,OUT=$shards_dir,MERGED=$dir/merged" \
        "$merge_job")"
    job_id="${id%%;*}"
    jobs_submitted+=("$job_id")
}

same_result() { # REFERENCE MERGED: every result file of the merge equals the single run's
    # (timing.json and the tool's folder manifest .cobot-track-output, which records the
    # command that wrote the folder, are not results)
    local ref=$1 got=$2 want have f
    want="$(cd "$ref" && find . -type f ! -name timing.json ! -name .cobot-track-output | sort)"
    have="$(cd "$got" && find . -type f ! -name .cobot-track-output | sort)"
    [[ $want == "$have" ]] || die "the merge wrote other files than the single run:
$(diff <(echo "$want") <(echo "$have"))"
    for f in $have; do
        cmp -s "$ref/$f" "$got/$f" || die "$got/${f#./} differs from the single-machine sweep"
    done
    log "identical to the single-machine sweep: $(echo "$have" | sed 's|^\./||' | tr '\n' ' ')"
}

# --- the single-machine reference -------------------------------------------------
log "single-machine sweep: $samples samples on $cpus threads"
t0=$SECONDS
"$bin" sweep "$scenario" --samples "$samples" --threads "$cpus" --out "$tmp/single" \
    >"$tmp/log/single.out" 2>&1 || { cat "$tmp/log/single.out" >&2; die "the single-machine sweep failed"; }
log "took $((SECONDS - t0)) s"

# --- 1: array job and merge ----------------------------------------------------------
run1="$tmp/run1"
mkdir -p "$run1"
submit_sweep "$run1"
array1=$job_id
submit_merge "$run1" "$run1/shards" "afterok:$array1"
merge1=$job_id
log "run 1: array job $array1 (tasks ${array1}_0..${array1}_$((shards - 1))), merge job $merge1 (afterok:$array1)"
wait_for "$array1"
wait_for "$merge1"
same_result "$tmp/single" "$run1/merged"
# How long a task ran (RunTime=[D-]HH:MM:SS), to time the cancellation in run 2.
shard_s="$(job_lines "$array1" | grep -o 'RunTime=[-0-9:]*' | awk -F'[=:-]' '
    { n++; s += (NF == 5 ? $2 * 86400 + $3 * 3600 + $4 * 60 + $5 : $2 * 3600 + $3 * 60 + $4) }
    END { printf "%.1f", n ? s / n : 4 }')"
log "a task ran ${shard_s} s on average"

# --- 2: interrupted tasks ------------------------------------------------------------
# Task 1 is cancelled midway (scancel) and requeued by hand (scontrol requeue); task 0 gets
# the time-limit warning that --signal=B:USR1@300 would send (SIGUSR1 to its batch script)
# and requeues itself. Both continue from their checkpoints.
run2="$tmp/run2"
mkdir -p "$run2"
submit_sweep "$run2"
array2=$job_id
submit_merge "$run2" "$run2/shards" "afterok:$array2"
merge2=$job_id
warned="${array2}_0"
victim="${array2}_1"
log "run 2: array job $array2, merge job $merge2 (afterok:$array2);" \
    "task $victim will be cancelled, task $warned warned of its time limit"

batch_shell() { # TASK: pid of the task's batch script (local id 0 of its batch step)
    local id
    id="$(field JobId "$(job_lines "$1")")"
    scontrol listpids "$id" 2>/dev/null | awk '$3 == "batch" && $4 == "0" { print $1; exit }'
}
deadline=$((SECONDS + timeout))
until [[ $(task_state "$victim") == RUNNING && $(task_state "$warned") == RUNNING \
    && -n $(batch_shell "$warned") ]]; do
    ((SECONDS < deadline)) || fail_job "$array2" "tasks $warned and $victim did not start"
    sleep 0.1
done
sleep "$(awk -v s="$shard_s" 'BEGIN { t = s * 0.3; printf "%.1f", t < 0.5 ? 0.5 : t }')"
shell_pid="$(batch_shell "$warned")"
[[ -n $shell_pid ]] || fail_job "$array2" "task $warned ended before its warning"
kill -USR1 "$shell_pid"
scancel "$victim"
log "sent SIGUSR1 to the batch script of $warned (pid $shell_pid); scancel $victim"
until [[ $(task_state "$victim") == CANCELLED ]]; do
    st="$(task_state "$victim")"
    case $st in
    COMPLETED | FAILED) fail_job "$array2" "task $victim ended $st before it was cancelled" ;;
    esac
    ((SECONDS < deadline)) || fail_job "$array2" "task $victim was not cancelled"
    sleep 0.2
done
checkpoint="$run2/shards/1.checkpoint.json"
[[ ! -e $run2/shards/1 ]] || fail_job "$array2" "the cancelled task completed its shard"
victim_started_over=0
if [[ -f $checkpoint ]]; then
    log "task $victim: CANCELLED, checkpoint $(basename "$checkpoint") written"
else
    # Cancelled before its first sample finished: nothing to keep, the requeued task starts
    # its shard over (the merge must still be identical).
    log "task $victim: CANCELLED before a sample finished (no checkpoint); the requeue starts over"
    victim_started_over=1
fi
# A cancelled task fails the afterok dependency on the array for good: Slurm 22.05 leaves
# the merge DependencyNeverSatisfied even once the requeued task has succeeded. The pending
# merge is told to wait for the tasks one by one instead.
scontrol requeue "$victim"
tasks="$(seq -s: -f "${array2}_%g" 0 $((shards - 1)))"
scontrol update JobId="$merge2" Dependency="afterok:$tasks"
log "requeued task $victim (scontrol requeue $victim);" \
    "merge job $merge2 waits for the tasks (scontrol update JobId=$merge2 Dependency=afterok:$tasks)"
for ((i = 0; i < 120; i++)); do # the reason is stale until the next scheduling pass
    [[ $(field Reason "$(job_lines "$merge2")") != DependencyNeverSatisfied ]] && break
    sleep 0.25
done
wait_for "$array2"
wait_for "$merge2"

resumed_check() { # TASK WHAT: the task's log shows WHAT, then a resume from midway
    local task=$1 what=$2 out resumed n per_shard
    per_shard=$(((samples - ${task##*_} + shards - 1) / shards)) # samples i % shards == index
    out="$(field StdOut "$(job_lines "$task")")"
    if ! grep -q "$what" "$out" && grep -q "partial output removed" "$out"; then
        # Stopped before its first sample finished: no checkpoint, the shard ran again.
        log "task $task was stopped before a sample finished; it ran its shard again"
        return 0
    fi
    grep -q "$what" "$out" || fail_job "$array2" "the log of $task does not show '$what'"
    resumed="$(grep -o 'resuming with [0-9]* samples done' "$out" | head -n 1 || true)"
    [[ -n $resumed ]] || fail_job "$array2" "task $task did not resume from its checkpoint"
    n="$(tr -dc 0-9 <<<"$resumed")"
    if ((n == 0 || n >= per_shard)); then
        fail_job "$array2" "task $task was stopped with $n of $per_shard samples done, not midway"
    fi
    log "task $task (restarts: $(field Restarts "$(job_lines "$task")")): $resumed of $per_shard, then finished"
}
if ((victim_started_over)); then
    # No checkpoint to resume from (checked above): the requeued run's log is a fresh run's.
    grep -q "resuming with" "$(field StdOut "$(job_lines "$victim")")" &&
        fail_job "$array2" "task $victim resumed, but no checkpoint was written"
    log "task $victim ran its shard again from the start"
else
    resumed_check "$victim" 'interrupted; checkpoint written'
fi
resumed_check "$warned" 'time limit near: requeueing'
same_result "$tmp/single" "$run2/merged"

# --- 3: merging an incomplete set of shards -----------------------------------------
partial="$tmp/partial"
mkdir -p "$partial/shards"
cp -r "$run1/shards/0" "$run1/shards/2" "$partial/shards/"
submit_merge "$partial" "$partial/shards" ""
merge3=$job_id
log "run 3: merge job $merge3 on shards 0 and 2 of $shards"
deadline=$((SECONDS + timeout))
while :; do
    case $(task_state "$merge3") in
    COMPLETED | FAILED | CANCELLED | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY) break ;;
    esac
    ((SECONDS < deadline)) || fail_job "$merge3" "merge job $merge3 not finished after $timeout s"
    sleep 0.5
done
[[ $(task_state "$merge3") == FAILED ]] || fail_job "$merge3" "merging 2 of $shards shards did not fail"
[[ ! -e $partial/merged ]] || die "merging 2 of $shards shards wrote $partial/merged"
message="$(grep 'shards missing' "$(field StdOut "$(job_lines "$merge3")")" || true)"
[[ $message == *"1/$shards, 3/$shards"* ]] \
    || fail_job "$merge3" "the failed merge does not name the missing shards 1/$shards and 3/$shards"
log "merge job $merge3 FAILED as it should: $message"

log "wall time $((SECONDS - started)) s"
log "merged result identical to the single-machine sweep"
