#!/usr/bin/env bash
# A behaviour snapshot: runs a fixed set of commands (every sweep strategy and continuation,
# the decaying law, Den Hartog, Duffing, an atlas, the harmonic map, time, validate, boundary,
# plot, a refused input and the paper gallery) with the binary $1 into the folder $2.
# Compare two snapshots with scripts/compare-snapshots.py OLD NEW (a restructure must give
# "differences: 0").
#
#   scripts/snapshot.sh BINARY OUT_DIR
set -u
B=$(realpath "$1"); O=$(realpath -m "$2"); rm -rf "$O"; mkdir -p "$O"
cd "$(dirname "$0")/.."
run() { local name=$1; shift; "$B" "$@" > "$O/$name.stdout" 2> "$O/$name.stderr"; echo "$name rc=$?" >> "$O/rc.txt"; }
run sweep sweep cases/table1.toml --out $O/sweep --quiet
run both sweep cases/table1.toml --direction both --out $O/both --quiet
run arc sweep cases/table1.toml --continuation arclength --out $O/arc --quiet
run cf sweep cases/table1.toml --strategy coarse-fine --out $O/cf --quiet
run seg sweep cases/table1.toml --strategy segments --out $O/seg --quiet
run dec sweep cases/fig17.toml --out $O/dec --quiet
run dh sweep cases/fig18.toml --out $O/dh --quiet
run duff sweep --system duffing --omega 0.5:2.0:0.01 --direction both --out $O/duff --quiet
run atlas atlas cases/atlas-tm.toml --out $O/atlas
run harm harmonics cases/fig16.toml --out $O/harm
run time time cases/table1.toml --omega 0.23 --out $O/time
run val validate cases/table1.toml --omega 0.25,0.5 --out $O/val
run bnd boundary cases/table1.toml
run bndj boundary cases/table1.toml --json
run plot plot $O/sweep/sweep.csv --kind 3 --out $O/plot3.png
run bad sweep cases/table1.toml --i1 -1 --out $O/bad
run paper paper --out $O/paper
