#!/usr/bin/env python3
"""Compares two behaviour snapshots of scripts/snapshot.sh: csv numerically (1e-12 relative),
JSON without its timing keys, the commands' messages without times and paths, PNG, npy and
every other file bytewise. Prints each difference; exits 1 if there is any.

    scripts/compare-snapshots.py OLD_DIR NEW_DIR

The segments strategy (seg/) steals work by timing, so only its PNGs are compared: its
points are the sequential sweep's to the Newton tolerance, not bit for bit."""
import sys, os, json, csv, math, re
A, B = sys.argv[1], sys.argv[2]
TOL = 1e-12
IGN = re.compile(r"(time|timing|seconds|elapsed|_s$|_ms$|wall|cpu|version|started|finished|date|utc|per_second|points_per|rate)", re.I)
bad = 0
def say(*a):
    global bad; bad += 1; print(*a)
def numeq(x, y):
    try:
        fx, fy = float(x), float(y)
    except ValueError:
        return x == y
    if math.isnan(fx) and math.isnan(fy): return True
    if fx == fy: return True
    return abs(fx - fy) <= TOL * max(abs(fx), abs(fy), 1e-300) or abs(fx-fy) < 1e-300
def cmp_csv(a, b, rel):
    ra = list(csv.reader(open(a))); rb = list(csv.reader(open(b)))
    if len(ra) != len(rb): say(rel, "rows", len(ra), len(rb)); return
    for i, (x, y) in enumerate(zip(ra, rb)):
        if len(x) != len(y): say(rel, "row", i, "fields", len(x), len(y)); return
        for j, (u, v) in enumerate(zip(x, y)):
            if not numeq(u, v): say(rel, f"row {i} col {ra[0][j] if j < len(ra[0]) else j}: {u} vs {v}"); return
def cmp_json(x, y, path, rel):
    if isinstance(x, dict) and isinstance(y, dict):
        for k in set(x) | set(y):
            if IGN.search(k): continue
            if k not in x or k not in y: say(rel, path + "/" + k, "missing on one side"); continue
            cmp_json(x[k], y[k], path + "/" + k, rel)
    elif isinstance(x, list) and isinstance(y, list):
        if len(x) != len(y): say(rel, path, "len", len(x), len(y)); return
        for i, (u, v) in enumerate(zip(x, y)): cmp_json(u, v, f"{path}[{i}]", rel)
    elif isinstance(x, (int, float)) and isinstance(y, (int, float)) and not isinstance(x, bool):
        if not numeq(x, y): say(rel, path, x, y)
    elif x != y:
        if isinstance(x, str) and isinstance(y, str) and IGN.search(path): return
        say(rel, path, repr(x)[:120], repr(y)[:120])
files = set()
for root in (A, B):
    for d, _, fs in os.walk(root):
        for f in fs: files.add(os.path.relpath(os.path.join(d, f), root))
for rel in sorted(files):
    # The segments strategy steals work by timing: its counters and the points' round-off vary run to run.
    if rel.startswith("seg/") and not rel.endswith(".png"): continue
    a, b = os.path.join(A, rel), os.path.join(B, rel)
    if not os.path.exists(a) or not os.path.exists(b): say(rel, "only in", A if os.path.exists(a) else B); continue
    if rel.endswith(".csv"): cmp_csv(a, b, rel)
    elif rel.endswith(".json"):
        try: cmp_json(json.load(open(a)), json.load(open(b)), "", rel)
        except Exception as e: say(rel, "json", e)
    elif rel.endswith(".stderr") or rel.endswith(".stdout") or rel.endswith(".md"):
        roots = sorted([os.path.abspath(A), os.path.abspath(B)], key=len, reverse=True)
        def unroot(t):
            for r in roots:
                t = t.replace(r, "@")
            return t
        norm = lambda t: unroot(re.sub(r"\| [0-9.]+ \|\n", "| T |\n", re.sub(r"[0-9]+\.[0-9]+ ?(s|ms|µs)\b", "T", t)))
        ta = norm(open(a, errors="replace").read()); tb = norm(open(b, errors="replace").read())
        if ta != tb: say(rel, "text differs")
    else:
        if open(a, "rb").read() != open(b, "rb").read(): say(rel, "bytes differ")
print("differences:", bad)
sys.exit(1 if bad else 0)
