#!/usr/bin/env bash
# One shard of a stickslip atlas per array task.
#
#   sbatch --array=1-N%P atlas-array.sbatch WORK_DIR N ATLAS_ARGS...
#
# Task K (SLURM_ARRAY_TASK_ID, 1-based) runs `stickslip atlas ATLAS_ARGS --shard K/N` into
# WORK_DIR/shard-K. N must equal the array's size (1-N). The `%P` suffix of --array is Slurm's
# throttle: at most P tasks of the array run at once (e.g. --array=1-400%50 keeps 50 nodes'
# worth busy and leaves the rest of the cluster to others); without it Slurm starts as many as
# the partition has room for.
#
# Every task runs with --resume: a task that was preempted, requeued or killed by its time
# limit continues from its last written lane group instead of starting again, and a task whose
# shard is already complete exits 0 at once. The shards share nothing, so tasks may run on any
# nodes, in any order; `stickslip atlas merge` (scripts/slurm/submit.sh chains it) joins them.
#
# STICKSLIP: the binary (default: `stickslip` on PATH). Threads: the task's CPUs
# (--cpus-per-task, default 1 here), through RAYON_NUM_THREADS.
#SBATCH --job-name=stickslip-atlas
#SBATCH --cpus-per-task=1
#SBATCH --output=%x-%A_%a.out
set -euo pipefail
k="${SLURM_ARRAY_TASK_ID:?run this as an array job: sbatch --array=1-N%P}"
work="${1:?usage: atlas-array.sbatch WORK_DIR N ATLAS_ARGS...}"
n="${2:?usage: atlas-array.sbatch WORK_DIR N ATLAS_ARGS...}"
shift 2
export RAYON_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}"
mkdir -p "$work"
exec "${STICKSLIP:-stickslip}" atlas "$@" --shard "$k/$n" --out "$work/shard-$k" --resume --quiet
