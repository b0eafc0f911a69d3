#!/usr/bin/env bash
# One prepared run on a real GPU (H100/H200 or any Vulkan adapter): the GPU-vs-CPU tests with
# the adapter required, then the evaluator throughput bench at nh = 12, N = 256 and at
# nh = 24, N = 1024, for batches of 1, 64, 1024, 16k and 256k points.
#
#   scripts/gpu-bench.sh [OUT_DIR]        (default: $OUT, else ./gpu-bench-out)
#
# Writes OUT_DIR/{env.txt, tests.txt, bench-nh12-n256.txt, bench-nh24-n1024.txt} (each bench
# file ends with the rows as JSON). Needs cargo with the crates cached (the machine may be
# offline: CARGO_NET_OFFLINE is set) and a Vulkan driver (NVIDIA's ICD, or Mesa's lavapipe).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-${OUT:-gpu-bench-out}}"
mkdir -p "$out"
export CARGO_NET_OFFLINE=true
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/xdg-$(id -u)}"
mkdir -p "$XDG_RUNTIME_DIR" && chmod 700 "$XDG_RUNTIME_DIR"

{
  date -u +"%Y-%m-%dT%H:%M:%SZ"
  uname -a
  grep -m1 "model name" /proc/cpuinfo || true
  nproc
  command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv || echo "no nvidia-smi"
  ls /usr/share/vulkan/icd.d/ /etc/vulkan/icd.d/ 2>/dev/null || true
  git rev-parse HEAD 2>/dev/null || true
} >"$out/env.txt" 2>&1

# The tests first: a wrong kernel must not be benchmarked.
STICKSLIP_REQUIRE_GPU=1 cargo test --release --test gpu_vs_cpu -- --nocapture >"$out/tests.txt" 2>&1 || {
  echo "GPU tests failed, see $out/tests.txt" >&2
  tail -30 "$out/tests.txt" >&2
  exit 1
}

run_bench() {
  local nh=$1 n=$2 sizes=$3
  STICKSLIP_BENCH_NH=$nh STICKSLIP_BENCH_N=$n STICKSLIP_BENCH_SIZES=$sizes STICKSLIP_BENCH_JSON=1 \
    cargo bench --bench gpu_evaluator >"$out/bench-nh$nh-n$n.txt" 2>&1
  grep -v "^{" "$out/bench-nh$nh-n$n.txt" | sed -n '/^machine/,/^\[/p' | grep -v '^\[' || true
}
run_bench 12 256 1,64,1024,16384,262144
run_bench 24 1024 1,64,1024,16384,65536
echo "results in $out"
