#!/usr/bin/env bash
# Submits a sharded stickslip atlas to Slurm: an array of N shard tasks, then the merge,
# chained with --dependency=afterok so that it starts only when every shard succeeded (and is
# cancelled, not left pending, when one fails).
#
#   scripts/slurm/submit.sh [--shards N] [--throttle P] [--cpus C] [--wait] WORK_DIR -- ATLAS_ARGS...
#
#   --shards N     shards (array tasks), default 4
#   --throttle P   at most P tasks at once (the array's %P), default: no throttle
#   --cpus C       CPUs per task, default 1
#   --wait         block until the merge has finished; exit with its status
#   extra sbatch options (partition, account, time limit) go in SBATCH_* environment
#   variables, e.g. SBATCH_PARTITION=compute SBATCH_TIMELIMIT=02:00:00
#
# The shards go to WORK_DIR/shard-K, the merged atlas to WORK_DIR/merged, the logs to
# WORK_DIR/logs. Size the array first with `stickslip atlas ATLAS_ARGS --shard 1/N --dry-run`.
# Prints the two job ids.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
shards=4 throttle="" cpus=1 wait=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --shards) shards="$2"; shift 2 ;;
    --throttle) throttle="%$2"; shift 2 ;;
    --cpus) cpus="$2"; shift 2 ;;
    --wait) wait=1; shift ;;
    --) shift; break ;;
    -*) echo "submit.sh: unknown option $1" >&2; exit 2 ;;
    *) work="$1"; shift ;;
  esac
done
: "${work:?usage: submit.sh [options] WORK_DIR -- ATLAS_ARGS...}"
[[ $# -gt 0 ]] || { echo "submit.sh: no atlas arguments after --" >&2; exit 2; }
[[ "$shards" =~ ^[1-9][0-9]*$ ]] || { echo "submit.sh: --shards $shards: a positive integer" >&2; exit 2; }
stickslip="${STICKSLIP:-$(command -v stickslip || true)}"
[[ -x "$stickslip" ]] || { echo "submit.sh: set STICKSLIP to the stickslip binary" >&2; exit 2; }
mkdir -p "$work/logs"
work="$(cd "$work" && pwd)"
# Refuse bad atlas arguments here, before anything is queued (exit 2 with the message).
"$stickslip" atlas "$@" --shard "1/$shards" --dry-run >&2
array=$(STICKSLIP="$stickslip" sbatch --parsable \
  --array="1-$shards$throttle" --cpus-per-task="$cpus" \
  --output="$work/logs/shard-%a.out" --export=ALL,STICKSLIP="$stickslip" \
  "$here/atlas-array.sbatch" "$work" "$shards" "$@")
array="${array%%;*}"
dirs=()
for k in $(seq 1 "$shards"); do dirs+=("$work/shard-$k"); done
merge_cmd="$(printf '%q ' "$stickslip" atlas merge "$work/merged" "${dirs[@]}")"
wait_flag=()
[[ $wait == 1 ]] && wait_flag=(--wait)
merge=$(sbatch --parsable "${wait_flag[@]}" --job-name=stickslip-merge \
  --dependency="afterok:$array" --kill-on-invalid-dep=yes \
  --output="$work/logs/merge.out" --wrap "$merge_cmd")
echo "array job $array ($shards shards), merge job ${merge%%;*} -> $work/merged"
