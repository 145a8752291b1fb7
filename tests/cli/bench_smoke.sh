#!/usr/bin/env bash
# Smoke test of the benchmark driver (tools/bench --size smoke, about a minute on 2 cores): it runs
# the baker and the photon baseline (caustic-photons) on every benchmark scene at small budgets,
# builds and cross-checks the references, and must write the CSV, one plot per scene and the
# Markdown report into its --out folder, with rows for both estimators and finite errors. Also
# checks caustic-photons and caustic-compare answer --help, and that the photon baseline does not
# depend on the thread count.
#
# Environment: CAUSTIC_BAKE (its build folder holds bench/caustic-photons and bench/caustic-compare),
# CAUSTICS_DATA_DIR (the data/ folder; the repository is its parent).
set -u

: "${CAUSTIC_BAKE:?set CAUSTIC_BAKE to the caustic-bake binary}"
: "${CAUSTICS_DATA_DIR:?set CAUSTICS_DATA_DIR to the data/ folder}"
PYTHON=/usr/bin/python3

build_dir=$(cd "$(dirname "$CAUSTIC_BAKE")/.." && pwd)
repo=$(cd "$CAUSTICS_DATA_DIR/.." && pwd)
photons="$build_dir/bench/caustic-photons"
compare="$build_dir/bench/caustic-compare"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/caustics-bench-smoke.XXXXXX") || { echo "FAIL: mktemp -d"; exit 1; }
trap 'rm -rf "$tmp"' EXIT

failures=0
pass() { echo "PASS $1"; }
skip() { echo "SKIP $1"; }
fail() {
  failures=$((failures + 1))
  echo "FAIL $1: $2"
  if [ -s "$tmp/stderr" ]; then sed 's/^/    stderr| /' "$tmp/stderr" | tail -n 25; fi
}

if ! "$PYTHON" -c 'import numpy, matplotlib' >/dev/null 2>&1; then
  skip "bench smoke: $PYTHON lacks numpy or matplotlib (install python3-numpy python3-matplotlib, or run tools/setup)"
  exit 0
fi

# --- --help --------------------------------------------------------------------------------------
for prog in "$photons" "$compare"; do
  name=$(basename "$prog")
  rc=0
  "$prog" --help >"$tmp/stdout" 2>"$tmp/stderr" || rc=$?
  if [ "$rc" -ne 0 ] || ! grep -q "Usage:" "$tmp/stdout"; then
    fail "$name --help" "exit status $rc or no usage line"
  else
    pass "$name --help"
  fi
done

# --- the photon baseline does not depend on the thread count ------------------------------------
scene="$CAUSTICS_DATA_DIR/scenes/glass_sphere.json"
ok=1
for t in 1 2; do
  "$photons" "$scene" -o "$tmp/p$t.vdb" --photons 20000 --seed 7 --threads $t --quiet \
    --stats "$tmp/p$t.json" >"$tmp/stdout" 2>"$tmp/stderr" || { fail "caustic-photons --threads $t" "exit status $?"; ok=0; }
done
if [ "$ok" -eq 1 ]; then
  if "$compare" "$tmp/p1.vdb" "$tmp/p2.vdb" --json >"$tmp/cmp.json" 2>"$tmp/stderr" \
     && msg=$("$PYTHON" - "$tmp/cmp.json" "$tmp/p1.json" 2>&1 <<'EOF'
import json, sys
c = json.load(open(sys.argv[1]))
s = json.load(open(sys.argv[2]))
if s.get("photons") != 20000 or not s.get("active_voxels", 0) > 0:
    print("stats: photons %r, active_voxels %r" % (s.get("photons"), s.get("active_voxels"))); sys.exit(1)
if c["rel_l1"] != 0 or c["voxels"] == 0:
    print("1 and 2 threads differ: rel L1 %r over %r voxels" % (c["rel_l1"], c["voxels"])); sys.exit(1)
print("%d voxels identical" % c["voxels"])
EOF
     ); then
    pass "caustic-photons is independent of the thread count ($msg)"
  else
    fail "caustic-photons is independent of the thread count" "${msg:-caustic-compare failed}"
  fi
fi

# --- closed form: photons on the flat mirror against the image source ------------------------------
# Measured 0.50% relative L1 at 1e6 photons (seed 1) against K = 8 (itself within ~0.2%); the
# estimator is deterministic, so the 2% bound is not a statistical test.
scene="$CAUSTICS_DATA_DIR/scenes/flat_mirror.json"
rc=0
"$photons" "$scene" -o "$tmp/fm.vdb" --photons 1000000 --seed 1 --quiet >"$tmp/stdout" 2>"$tmp/stderr" || rc=$?
if [ "$rc" -ne 0 ]; then
  fail "photons vs image source" "caustic-photons exit status $rc"
elif ! "$compare" "$tmp/fm.vdb" --analytic-mirror "$scene" --samples 8 --json >"$tmp/cmp.json" 2>"$tmp/stderr"; then
  fail "photons vs image source" "caustic-compare --analytic-mirror failed"
elif msg=$("$PYTHON" - "$tmp/cmp.json" 2>&1 <<'EOF'
import json, sys
c = json.load(open(sys.argv[1]))
line = "rel L1 %.4f, RMSE %.4f, bias %+.4f over %d voxels" % (c["rel_l1"], c["rel_rmse"], c["rel_bias"], c["voxels"])
print(line)
sys.exit(0 if c["voxels"] > 1000 and c["rel_l1"] < 0.02 and abs(c["rel_bias"]) < 0.01 else 1)
EOF
); then
  pass "photons vs image source ($msg)"
else
  fail "photons vs image source" "$msg (expected rel L1 < 0.02, |bias| < 0.01)"
fi

# --- tools/bench --size smoke --------------------------------------------------------------------
out="$tmp/bench"
docs_before=$(stat -c %Y "$repo/docs/benchmarks.md" 2>/dev/null || echo none)
rc=0
"$PYTHON" "$repo/tools/bench" --size smoke --scenes glass_sphere,ring,flat_mirror --out "$out" --bin "$build_dir" >"$tmp/stdout" 2>"$tmp/stderr" || rc=$?
if [ "$rc" -ne 0 ]; then
  fail "tools/bench --size smoke" "exit status $rc"
else
  pass "tools/bench --size smoke"
fi

missing=()
for f in bench.csv bench_runs.csv benchmarks.md glass_sphere.png ring.png flat_mirror.png; do
  [ -s "$out/$f" ] || missing+=("$f")
done
if [ ${#missing[@]} -ne 0 ]; then
  fail "bench outputs" "missing or empty in --out: ${missing[*]}"
else
  pass "bench outputs (CSV, Markdown, 3 plots)"
fi

if [ -s "$out/bench.csv" ] && [ -s "$out/benchmarks.md" ]; then
  if msg=$("$PYTHON" - "$out" 2>&1 <<'EOF'
import csv, math, os, sys
out = sys.argv[1]
rows = list(csv.DictReader(open(os.path.join(out, "bench.csv"))))
problems = []
for scene in ("glass_sphere", "ring", "flat_mirror"):
    ests = {r["estimator"] for r in rows if r["scene"] == scene}
    if not any(e.startswith("baker") for e in ests) or "photons" not in ests:
        problems.append("%s: estimators %s, expected baker and photons rows" % (scene, sorted(ests)))
for r in rows:
    for k in ("time_s", "rel_l1", "rel_rmse", "rel_max", "image_rel_l1", "image_rel_rmse"):
        v = float(r[k])
        if not math.isfinite(v) or v < 0:
            problems.append("%s %s %s: %s = %s" % (r["scene"], r["estimator"], r["label"], k, r[k]))
# More photons must not be worse by much on the analytic scene (a sanity check of the metric).
fm = sorted((int(r["photons"]), float(r["rel_l1"])) for r in rows
            if r["scene"] == "flat_mirror" and r["estimator"] == "photons")
if len(fm) >= 2 and not fm[-1][1] < fm[0][1]:
    problems.append("flat_mirror photons: error does not fall with the photon count: %s" % fm)
md = open(os.path.join(out, "benchmarks.md")).read()
for needle in ("tools/bench --size smoke", "## Time to error", "| glass_sphere |", "photons / best baker",
               "| image rel. L1 |"):
    if needle not in md:
        problems.append("benchmarks.md lacks %r" % needle)
for png in ("glass_sphere.png", "ring.png", "flat_mirror.png"):
    with open(os.path.join(out, png), "rb") as f:
        if f.read(8) != b"\x89PNG\r\n\x1a\n":
            problems.append("%s is not a PNG" % png)
if problems:
    print("; ".join(problems)); sys.exit(1)
print("%d rows" % len(rows))
EOF
  ); then
    pass "bench CSV and Markdown ($msg)"
  else
    fail "bench CSV and Markdown" "$msg"
  fi
fi

# Smoke mode writes its Markdown into --out, never into docs/.
if [ "$(stat -c %Y "$repo/docs/benchmarks.md" 2>/dev/null || echo none)" != "$docs_before" ]; then
  fail "smoke leaves docs/ alone" "docs/benchmarks.md changed"
else
  pass "smoke leaves docs/ alone"
fi

if [ "$failures" -ne 0 ]; then
  echo "bench_smoke: $failures failure(s)"
  exit 1
fi
echo "bench_smoke: all checks passed"
exit 0
