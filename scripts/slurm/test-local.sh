#!/usr/bin/env bash
# Tests the Slurm recipe against a real Slurm: a one-node cluster (slurmctld + slurmd on this
# machine, localhost only) with a minimal configuration in a temporary folder, a small atlas
# submitted with scripts/slurm/submit.sh in 4 shards, and the merged result checked byte for
# byte against the same atlas run unsharded (atlas.json apart from its timings). Installs
# Debian's slurmctld, slurmd, slurm-client and munge where missing (needs root). Stops the
# daemons it started, by the pids they wrote, and nothing else.
#
#   scripts/slurm/test-local.sh [STICKSLIP_BINARY]
#
# Prints the wall times of the array, the merge and the unsharded run; exit 0 when the merged
# atlas equals the unsharded one.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
stickslip="$(realpath "${1:-$root/target/release/stickslip}")"
[[ -x "$stickslip" ]] || { echo "test-local.sh: no binary at $stickslip (cargo build --release)" >&2; exit 2; }

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null
fi

tmp="$(mktemp -d /tmp/stickslip-slurm.XXXXXX)"
started_munge=0
cleanup() {
  local rc=$?
  for f in "$tmp/slurmd.pid" "$tmp/slurmctld.pid"; do
    [[ -f "$f" ]] && kill "$(cat "$f")" 2>/dev/null || true
  done
  if [[ $started_munge == 1 && -f /run/munge/munged.pid ]]; then
    kill "$(cat /run/munge/munged.pid)" 2>/dev/null || true
  fi
  # The daemons exit within a second of SIGTERM; the folder goes after them.
  sleep 1
  if [[ $rc != 0 ]]; then
    for log in "$tmp"/*.log "$tmp"/work/logs/*.out; do
      [[ -f "$log" ]] && { echo "--- $log"; tail -n 20 "$log"; } >&2
    done
  fi
  rm -rf "$tmp"
  exit $rc
}
trap cleanup EXIT

# munge: a key (once per machine), then the daemon where none runs.
if [[ ! -s /etc/munge/munge.key ]]; then
  mkdir -p /etc/munge
  dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
  chmod 400 /etc/munge/munge.key
fi
mkdir -p /var/lib/munge /var/log/munge /run/munge
chown root:root /etc/munge /etc/munge/munge.key /var/lib/munge /var/log/munge /run/munge
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  munged --force
  started_munge=1
  for _ in $(seq 50); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.1; done
fi

host="$(hostname -s)"
cpus="$(nproc)"
cat > "$tmp/slurm.conf" <<CONF
ClusterName=stickslip-test
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
SchedulerParameters=sched_interval=1
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
mkdir -p "$tmp/state" "$tmp/spool"
export SLURM_CONF="$tmp/slurm.conf"
slurmctld -c
slurmd -c
for _ in $(seq 100); do
  sinfo -h -o %t 2>/dev/null | grep -qx idle && break
  sleep 0.2
done
sinfo -h -o %t | grep -qx idle || { echo "test-local.sh: the node did not come up" >&2; exit 1; }

# The atlas: T_m x T_p of the paper's system (12 lanes), small enough for seconds.
args=(cases/table1.toml --omega 0.2:1.0:0.01 --harmonics 8 --vary tm=0:0.6:0.2 --vary tp=1.2:1.6:0.2 --backend cpu)
cd "$root"
now() { date +%s.%N; }
t0=$(now)
"$stickslip" atlas "${args[@]}" --quiet --out "$tmp/whole"
t1=$(now)
STICKSLIP="$stickslip" "$root/scripts/slurm/submit.sh" --shards 4 --throttle 2 --wait "$tmp/work" -- "${args[@]}" 2>"$tmp/submit.log"
t2=$(now)
# The array's own span, from the shards' atlas.json (total_s) is in their folders; the merge's
# from its log line.
merge_line="$(tail -n 1 "$tmp/work/logs/merge.out")"
cat "$tmp/submit.log" | grep -v '^$' >&2 || true

# Byte for byte: every file of the unsharded set, atlas.json apart from its timings.
fail=0
while read -r f; do
  [[ -z "$f" ]] && continue
  if [[ "$f" == atlas.json ]]; then
    python3 - "$tmp/whole/$f" "$tmp/work/merged/$f" <<'PY' || fail=1
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
for j in (a, b):
    j.pop("timings")
sys.exit(0 if a == b else "atlas.json differs apart from timings")
PY
  elif ! cmp -s "$tmp/whole/$f" "$tmp/work/merged/$f"; then
    echo "test-local.sh: $f differs" >&2
    fail=1
  fi
done < "$tmp/whole/.stickslip-set"
[[ $fail == 0 ]] || exit 1
shard_s=$(python3 -c "
import json,sys
print(' '.join('%.3f' % json.load(open('$tmp/work/shard-%d/atlas.json' % k))['timings']['total_s'] for k in range(1,5)))")
printf 'slurm-local: unsharded %.2f s; array of 4 shards + merge through Slurm %.2f s (shards %s s each); %s\n' \
  "$(echo "$t1 - $t0" | bc -l)" "$(echo "$t2 - $t1" | bc -l)" "$shard_s" "$merge_line"
echo "slurm-local: the merged atlas equals the unsharded one byte for byte"
