#!/usr/bin/env bash
# End to end: bake data/scenes/flat_mirror.json with --stats, check the statistics and the grids in
# the .vdb (with pyopenvdb and vdb_print where installed), render it at the scene's size with a PNG
# preview, and check that both programs answer --help.
#
# Environment: CAUSTIC_BAKE, CAUSTIC_RENDER (binaries), CAUSTICS_DATA_DIR (the data/ folder).
set -u

: "${CAUSTIC_BAKE:?set CAUSTIC_BAKE to the caustic-bake binary}"
: "${CAUSTIC_RENDER:?set CAUSTIC_RENDER to the caustic-render binary}"
: "${CAUSTICS_DATA_DIR:?set CAUSTICS_DATA_DIR to the data/ folder}"
PYTHON=/usr/bin/python3

tmp=$(mktemp -d "${TMPDIR:-/tmp}/caustics-end-to-end.XXXXXX") || { echo "FAIL: mktemp -d"; exit 1; }
trap 'rm -rf "$tmp"' EXIT

scene="$CAUSTICS_DATA_DIR/scenes/flat_mirror.json"
vdb="$tmp/flat_mirror.vdb"
stats="$tmp/flat_mirror.json"
exr="$tmp/flat_mirror.exr"
png="$tmp/flat_mirror.png"

failures=0
pass() { echo "PASS $1"; }
skip() { echo "SKIP $1"; }
fail() {
  failures=$((failures + 1))
  echo "FAIL $1: $2"
  if [ -s "$tmp/stderr" ]; then sed 's/^/    stderr| /' "$tmp/stderr" | head -n 20; fi
}

if [ ! -f "$scene" ]; then
  echo "FAIL: scene $scene not found"
  exit 1
fi

# --- --help ------------------------------------------------------------------------------------
for prog in "$CAUSTIC_BAKE" "$CAUSTIC_RENDER"; do
  name=$(basename "$prog")
  rc=0
  "$prog" --help >"$tmp/stdout" 2>"$tmp/stderr" || rc=$?
  if [ "$rc" -ne 0 ]; then
    fail "$name --help" "exit status $rc"
  elif ! grep -q "Usage:" "$tmp/stdout" || ! grep -q -e "--output" "$tmp/stdout" \
       || ! grep -q "scene" "$tmp/stdout"; then
    fail "$name --help" "stdout lacks a usage line with the scene and --output"
  else
    pass "$name --help"
  fi
done

# --- bake --------------------------------------------------------------------------------------
rc=0
"$CAUSTIC_BAKE" "$scene" -o "$vdb" --stats "$stats" --quiet >"$tmp/stdout" 2>"$tmp/stderr" || rc=$?
baked=0
if [ "$rc" -ne 0 ]; then
  fail "bake flat_mirror" "exit status $rc"
elif [ ! -s "$vdb" ]; then
  fail "bake flat_mirror" "exit 0 but $vdb is missing or empty"
else
  pass "bake flat_mirror"
  baked=1
fi

if [ "$baked" -eq 1 ]; then
  leftover=$(cd "$tmp" && ls -A | grep -v -x -e flat_mirror.vdb -e flat_mirror.json -e stdout -e stderr || true)
  if [ -n "$leftover" ]; then fail "bake leaves only its outputs" "also found: $(echo $leftover)"
  else pass "bake leaves only its outputs"; fi

  # The statistics: valid JSON, with beams and active voxels.
  if [ ! -s "$stats" ]; then
    fail "stats JSON" "$stats is missing or empty"
  elif msg=$("$PYTHON" - "$stats" 2>&1 <<'EOF'
import json, sys
with open(sys.argv[1]) as f:
    s = json.load(f)
problems = []
for key in ("beams", "active_voxels"):
    v = s.get(key)
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not v > 0:
        problems.append("%s = %r, expected a number > 0" % (key, v))
if problems:
    print("; ".join(problems))
    sys.exit(1)
print("beams = %s, active_voxels = %s" % (s["beams"], s["active_voxels"]))
EOF
  ); then
    pass "stats JSON ($msg)"
  else
    fail "stats JSON" "$msg"
  fi

  # The grids, read back with pyopenvdb.
  if ! "$PYTHON" -c 'import pyopenvdb' >/dev/null 2>&1; then
    skip "pyopenvdb grids: pyopenvdb is not importable by $PYTHON (install python3-openvdb)"
  elif msg=$("$PYTHON" - "$vdb" 2>&1 <<'EOF'
import sys
import pyopenvdb as vdb
path = sys.argv[1]
grids, _ = vdb.readAll(path)
by_name = {g.name: g for g in grids}
want = {"fluence": vdb.FloatGrid, "fluence_rgb": vdb.Vec3SGrid, "flux": vdb.Vec3SGrid}
problems = []
for name, cls in want.items():
    g = by_name.get(name)
    if g is None:
        problems.append("no grid named %r (found %s)" % (name, sorted(by_name)))
    elif not isinstance(g, cls):
        problems.append("grid %r is a %s, expected %s" % (name, type(g).__name__, cls.__name__))
    elif g.activeVoxelCount() <= 0:
        problems.append("grid %r has no active voxels" % name)
if problems:
    print("; ".join(problems))
    sys.exit(1)
print(", ".join("%s %s %d voxels" % (n, type(by_name[n]).__name__, by_name[n].activeVoxelCount())
                for n in want))
EOF
  ); then
    pass "pyopenvdb grids ($msg)"
  else
    fail "pyopenvdb grids" "$msg"
  fi

  # The grids, listed by vdb_print.
  if ! command -v vdb_print >/dev/null 2>&1; then
    skip "vdb_print grids: vdb_print is not installed (libopenvdb-tools)"
  else
    rc=0
    vdb_print "$vdb" >"$tmp/stdout" 2>"$tmp/stderr" || rc=$?
    missing=()
    # One line per grid: name, value type, bounding box, ...
    for g in "fluence float" "fluence_rgb vec3s" "flux vec3s"; do
      grep -q -E "^${g% *}[[:space:]]+${g#* }[[:space:]]" "$tmp/stdout" || missing+=("${g% *} (${g#* })")
    done
    if [ "$rc" -ne 0 ]; then
      fail "vdb_print grids" "exit status $rc"
    elif [ ${#missing[@]} -ne 0 ]; then
      fail "vdb_print grids" "not listed: ${missing[*]}; vdb_print said: $(tr '\n' '|' <"$tmp/stdout")"
    else
      pass "vdb_print grids ($(grep -c . "$tmp/stdout") lines)"
    fi
  fi

  # --- render ----------------------------------------------------------------------------------
  rc=0
  "$CAUSTIC_RENDER" "$scene" --caustics "$vdb" -o "$exr" --png "$png" --quiet \
    >"$tmp/stdout" 2>"$tmp/stderr" || rc=$?
  if [ "$rc" -ne 0 ]; then
    fail "render flat_mirror" "exit status $rc"
  elif [ ! -s "$exr" ] || [ ! -s "$png" ]; then
    fail "render flat_mirror" "exit 0 but $(basename "$exr") or $(basename "$png") is missing or empty"
  else
    # The PNG is the scene's size (the camera's width and height).
    if msg=$("$PYTHON" - "$scene" "$png" "$exr" 2>&1 <<'EOF'
import json, struct, sys
with open(sys.argv[1]) as f:
    cam = json.load(f)["camera"]
with open(sys.argv[2], "rb") as f:
    head = f.read(24)
if head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
    print("the PNG has no PNG signature"); sys.exit(1)
w, h = struct.unpack(">II", head[16:24])
with open(sys.argv[3], "rb") as f:
    if f.read(4) != b"\x76\x2f\x31\x01":
        print("the EXR has no OpenEXR magic number"); sys.exit(1)
if (w, h) != (cam["width"], cam["height"]):
    print("the PNG is %dx%d, the camera %dx%d" % (w, h, cam["width"], cam["height"])); sys.exit(1)
print("%dx%d" % (w, h))
EOF
    ); then
      pass "render flat_mirror ($msg, EXR and PNG)"
    else
      fail "render flat_mirror" "$msg"
    fi
  fi
fi

# --- lightmaps (bake/lightmap.h) ---------------------------------------------------------------
# The floor's lightmap under its default name beside -o, with its header; a named file; a wrong
# receiver or extension: exit 1, a message naming it, and nothing written.
mkdir -p "$tmp/lm"
rc=0
"$CAUSTIC_BAKE" "$scene" -o "$tmp/lm/fm.vdb" --lightmap floor --lightmap mirror_floor=ignored.exr --quiet \
  >"$tmp/stdout" 2>"$tmp/stderr" || rc=$?
if [ "$rc" -ne 1 ] || ! grep -q "\-\-lightmap mirror_floor: no shape of" "$tmp/stderr" || [ -n "$(ls -A "$tmp/lm")" ]; then
  fail "lightmap of an unknown receiver" "exit status $rc (expected 1), or no message, or files left in $tmp/lm"
else
  pass "lightmap of an unknown receiver: exit 1, named, nothing written"
fi
rc=0
"$CAUSTIC_BAKE" "$scene" -o "$tmp/lm/fm.vdb" --lightmap floor="$tmp/lm/floor.png" --quiet >"$tmp/stdout" 2>"$tmp/stderr" || rc=$?
if [ "$rc" -ne 1 ] || ! grep -q "the lightmap must be an .exr file" "$tmp/stderr"; then
  fail "lightmap with a .png path" "exit status $rc (expected 1), or no message"
else
  pass "lightmap with a .png path is refused"
fi
rc=0
# (--lightmap takes one value: the scene may follow it.)
"$CAUSTIC_BAKE" --lightmap floor "$scene" -o "$tmp/lm/fm.vdb" --lightmap-resolution 128 --quiet \
  >"$tmp/stdout" 2>"$tmp/stderr" || rc=$?
lm="$tmp/lm/fm.lightmap.floor.exr"
if [ "$rc" -ne 0 ] || [ ! -s "$lm" ]; then
  fail "lightmap of the floor" "exit status $rc, or no $lm"
elif command -v oiiotool >/dev/null 2>&1; then
  info=$(oiiotool --info -v "$lm" 2>&1)
  if ! grep -q "128 x  128, 3 channel, float" <<<"$info" || ! grep -q 'caustic_unit_irradiance: "W/m2"' <<<"$info" \
     || ! grep -q 'caustic_receiver: "floor"' <<<"$info"; then
    fail "lightmap of the floor" "unexpected header: $(head -c 400 <<<"$info")"
  else
    pass "lightmap of the floor (128 x 128 float RGB, units and receiver in the header)"
  fi
else
  pass "lightmap of the floor (written; oiiotool missing, header not read)"
fi

# --- --progress-format json (bake/progress.h; the Blender add-on's bake button reads it) --------
rc=0
"$CAUSTIC_BAKE" "$scene" -o "$tmp/progress.vdb" -q --progress-format json 2>"$tmp/stderr" || rc=$?
why=$("$PYTHON" - "$tmp/stderr" <<'PY'
import json, sys
lines = [l for l in open(sys.argv[1]).read().splitlines() if l]
stages, why = [], []
for l in lines:
    try:
        p = json.loads(l)["progress"]
    except Exception:
        why.append("not a JSON progress line: %r" % l[:80])
        continue
    if not (0 <= p["done"] <= p["total"] and p["seconds"] >= 0):
        why.append("done/total/seconds out of range: %r" % l)
    if p.get("finished"):
        if p["done"] != p["total"]:
            why.append("a stage finished before its end: %r" % l)
        stages.append(p["label"].rsplit(": ", 1)[-1])
if stages != ["light image", "rasterizing", "writing"]:
    why.append("finished stages %s, not light image, rasterizing, writing" % stages)
print("; ".join(why))
PY
)
if [ "$rc" -ne 0 ] || [ -n "$why" ]; then
  fail "--progress-format json: one JSON object per line, each stage from start to finish" "exit $rc; $why"
else
  pass "--progress-format json: one JSON object per line, each stage from start to finish (with -q)"
fi
rc=0
"$CAUSTIC_BAKE" "$scene" -o "$tmp/progress.vdb" --progress-format xml 2>"$tmp/stderr" || rc=$?
if [ "$rc" -eq 1 ] && grep -q -- "--progress-format" "$tmp/stderr" && grep -q "xml" "$tmp/stderr"; then
  pass "--progress-format xml: exit 1 naming the option and the value"
else
  fail "--progress-format xml: exit 1 naming the option and the value" "exit $rc"
fi

if [ "$failures" -ne 0 ]; then
  echo "end_to_end: $failures failure(s)"
  exit 1
fi
echo "end_to_end: all checks passed"
exit 0
