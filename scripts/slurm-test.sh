#!/usr/bin/env bash
# A campaign as a Slurm job array on a one-node cluster started here:
# installs Debian's slurm-wlm and munge if needed, writes a one-node
# slurm.conf (proctrack/linuxproc, task/none, select/cons_tres, this
# machine's CPUs and memory), starts munged, slurmctld and slurmd by hand,
# submits the campaign as a job array, cancels one task once it has stored
# a part, resubmits that task, merges, and checks that summary.json and
# every part are bit-identical to a single-process run of the same
# campaign. The daemons it started are stopped by their pids on exit.
#
# Usage: scripts/slurm-test.sh [SIM_HOST_BINARY]   (default: target/release/sim-host)
# When the cluster cannot run here (no root, no packages) it says SKIPPED
# and why, and exits 0; SLURM_TEST_REQUIRED=1 makes that a failure.
set -euo pipefail
cd "$(dirname "$0")/.."
SIM=$(realpath "${1:-target/release/sim-host}")
[ -x "$SIM" ] || { echo "slurm test: $SIM is not an executable (build sim-host first)" >&2; exit 1; }

say() { printf '\n== slurm: %s\n' "$*"; }
skip() {
  echo "slurm test SKIPPED: $*"
  [ "${SLURM_TEST_REQUIRED:-0}" = 1 ] && exit 1
  exit 0
}
as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo -n "$@"; fi; }
as_root true 2>/dev/null || skip "starting slurmd needs root (or password-less sudo)"

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  say "Debian packages slurm-wlm, munge"
  as_root apt-get update -qq || skip "apt-get update failed"
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null || skip "cannot install slurm-wlm and munge"
fi

W=$(mktemp -d /tmp/gc-slurm.XXXXXX)
chmod 755 "$W"
started=()
stop_daemons() {
  for pidfile in "${started[@]}"; do
    [ -s "$pidfile" ] && as_root kill "$(cat "$pidfile")" 2>/dev/null || true
  done
  for pidfile in "${started[@]}"; do
    for _ in $(seq 50); do
      [ -s "$pidfile" ] && as_root kill -0 "$(cat "$pidfile")" 2>/dev/null || break
      sleep 0.1
    done
  done
}
trap stop_daemons EXIT
logs() { for f in "$W"/*.log "$W"/munge/*.log; do echo "--- $f"; tail -20 "$f"; done; }

say "munged"
if pgrep -x munged >/dev/null; then
  echo "munged already running; using it"
else
  as_root install -d -o munge -g munge -m 0755 /run/munge
  as_root install -d -o munge -g munge -m 0700 /var/lib/munge /var/log/munge /etc/munge
  [ -s /etc/munge/munge.key ] || as_root mungekey --create --keyfile=/etc/munge/munge.key
  as_root chown munge:munge /etc/munge/munge.key
  as_root chmod 0400 /etc/munge/munge.key
  as_root install -d -o munge -g munge -m 0755 "$W/munge"
  as_root runuser -u munge -- munged --pid-file="$W/munge/munged.pid" --log-file="$W/munge/munged.log" ||
    skip "munged does not start: $(tail -3 "$W/munge/munged.log" 2>/dev/null)"
  started+=("$W/munge/munged.pid")
fi

say "slurm.conf for one node"
host=$(hostname -s)
node=$(slurmd -C | head -1 | sed -E "s/^NodeName=[^ ]+/NodeName=$host NodeAddr=127.0.0.1/; s/RealMemory=([0-9]+)/RealMemory=\1/")
mem=$(sed -nE 's/.*RealMemory=([0-9]+).*/\1/p' <<<"$node")
node=$(sed -E "s/RealMemory=[0-9]+/RealMemory=$((mem * 9 / 10))/" <<<"$node")
mkdir -p "$W/state" "$W/spool"
cat >"$W/slurm.conf" <<EOF
ClusterName=gc
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
KillWait=5
StateSaveLocation=$W/state
SlurmdSpoolDir=$W/spool
SlurmctldPidFile=$W/slurmctld.pid
SlurmdPidFile=$W/slurmd.pid
SlurmctldLogFile=$W/slurmctld.log
SlurmdLogFile=$W/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
$node State=UNKNOWN
PartitionName=main Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$W/slurm.conf"
grep -E '^NodeName' "$SLURM_CONF"

say "slurmctld and slurmd"
started+=("$W/slurmctld.pid" "$W/slurmd.pid")
as_root env SLURM_CONF="$SLURM_CONF" slurmctld -i || { logs; skip "slurmctld does not start here"; }
as_root env SLURM_CONF="$SLURM_CONF" slurmd || { logs; skip "slurmd does not start here"; }
for _ in $(seq 100); do
  sinfo -h -o '%T' 2>/dev/null | grep -qx idle && break
  sleep 0.2
done
sinfo -h -o '%T' | grep -qx idle || { sinfo; logs; skip "the node did not become idle"; }
sinfo

# The campaign: the reference scenario in parts of 25 samples, 4 tasks
# of 1 CPU (two run at once on two cores), 8 parts each.
cat >"$W/scenario.toml" <<EOF
name = "slurm-test"
samples = 800
part_size = 25
bootstrap = 500
# The scheduler is under test, not the guidance: the plan's rows fly in
# milliseconds per sample.
[guidance]
tg = "nominal"
dg = "nominal"
EOF
ntasks=4

say "one process (2 threads)"
t0=$(date +%s.%N)
"$SIM" campaign --scenario "$W/scenario.toml" --threads 2 --out "$W/single" 2>"$W/single.err" >/dev/null || { cat "$W/single.err"; exit 1; }
t1=$(date +%s.%N)
single_s=$(echo "$t1 - $t0" | bc)

wait_job() { # until no task of job $1 is pending or running
  for _ in $(seq 1200); do
    [ -z "$(squeue -h -j "$1" -o %i 2>/dev/null)" ] && return 0
    sleep 0.1
  done
  echo "job $1 did not finish" >&2; squeue; logs; exit 1
}
say "job array of $ntasks tasks"
"$SIM" campaign --scenario "$W/scenario.toml" --shard "/$ntasks" --threads 1 --out "$W/clean" --emit-sbatch "$W/clean.sbatch"
t0=$(date +%s.%N)
wait_job "$(sbatch --parsable "$W/clean.sbatch")"
t1=$(date +%s.%N)
clean_s=$(echo "$t1 - $t0" | bc)
cmp "$W/single/summary.json" "$W/clean/summary.json"

say "job array of $ntasks tasks, task 1 cancelled mid-run, resubmitted"
"$SIM" campaign --scenario "$W/scenario.toml" --shard "/$ntasks" --threads 1 --out "$W/array" --emit-sbatch "$W/campaign.sbatch"
t0=$(date +%s.%N)
job=$(sbatch --parsable "$W/campaign.sbatch")
echo "submitted job array $job"
# Task 1 flies parts 1, 5, 9, ...: cancel it once its first part is stored.
for _ in $(seq 1200); do
  [ -e "$W/array/samples/part-00001.parquet" ] && break
  sleep 0.02
done
[ -e "$W/array/samples/part-00001.parquet" ] || { echo "task 1 stored nothing" >&2; logs; exit 1; }
scancel "${job}_1"
echo "cancelled task ${job}_1 after its first part"
wait_job "$job"
state=$(scontrol show job "${job}_1" | sed -nE 's/.*JobState=([A-Z]+).*/\1/p' | head -1)
echo "task ${job}_1: $state"
[ "$state" = CANCELLED ] || { echo "task 1 was not cancelled mid-run (state $state)" >&2; exit 1; }
set +e
"$SIM" status "$W/array" --shards "$ntasks"
rc=$?
set -e
[ "$rc" = 3 ] || { echo "status after the cancel: expected exit 3 (incomplete), got $rc" >&2; exit 1; }
[ ! -e "$W/array/summary.json" ] || { echo "summary.json written with a shard missing" >&2; exit 1; }
job2=$(sbatch --parsable --array=1 "$W/campaign.sbatch")
echo "resubmitted task 1 as job $job2"
wait_job "$job2"
t1=$(date +%s.%N)
array_s=$(echo "$t1 - $t0" | bc)
"$SIM" status "$W/array" --shards "$ntasks"

say "merge and compare with the single-process run"
"$SIM" merge "$W/array" >/dev/null
cmp "$W/single/summary.json" "$W/array/summary.json"
for f in "$W/single/samples/"part-*.parquet; do
  cmp "$f" "$W/array/samples/$(basename "$f")"
done
echo "summary.json and $(ls "$W/single/samples" | wc -l) parts bit-identical to the single-process run"
printf 'wall time: one process on 2 threads %.1f s; job array of %d tasks of 1 CPU %.1f s; the same with task 1 cancelled and resubmitted %.1f s\n' \
  "$single_s" "$ntasks" "$clean_s" "$array_s"
trap - EXIT
stop_daemons
rm -rf "$W"
