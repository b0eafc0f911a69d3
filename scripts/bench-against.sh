#!/usr/bin/env bash
# Times two stickslip binaries against each other in alternation (A, B, A, B, ...), so that a
# host whose speed drifts slows both alike: `stickslip bench --only W --json` per round, then
# per workload the median over rounds of each binary's median and the median of the rounds'
# B/A ratios.
#
#   scripts/bench-against.sh OLD_BINARY NEW_BINARY [ROUNDS] [WORKLOADS] [REPEATS]
#   (defaults: 7 rounds, workloads a,c,g, 9 repeats per workload and round)
set -euo pipefail
old=$1 new=$2 rounds=${3:-7} only=${4:-a,c,g} repeats=${5:-9}
dir=$(mktemp -d)
for r in $(seq 1 "$rounds"); do
  "$old" bench --only "$only" --repeats "$repeats" --json > "$dir/old-$r.json"
  "$new" bench --only "$only" --repeats "$repeats" --json > "$dir/new-$r.json"
done
python3 - "$dir" "$rounds" <<'PY'
import json, statistics, sys
d, rounds = sys.argv[1], int(sys.argv[2])
load = lambda side, r: {w["id"]: w for w in json.load(open(f"{d}/{side}-{r}.json"))["workloads"]}
runs = [(load("old", r), load("new", r)) for r in range(1, rounds + 1)]
print(f"{'workload':<40} {'old us/pt':>10} {'new us/pt':>10} {'new/old':>8} {'q1-q3':>12}")
for wid in runs[0][0]:
    o = [a[wid]["us_per_point"] for a, _ in runs]
    n = [b[wid]["us_per_point"] for _, b in runs]
    ratios = sorted(y / x for x, y in zip(o, n))
    q = statistics.quantiles(ratios, n=4) if len(ratios) > 1 else [ratios[0]] * 3
    name = runs[0][0][wid]["name"]
    print(f"({wid}) {name:<36} {statistics.median(o):>10.2f} {statistics.median(n):>10.2f} "
          f"{statistics.median(ratios):>8.3f} {q[0]:>5.3f}-{q[2]:<5.3f}")
PY
rm -rf "$dir"
