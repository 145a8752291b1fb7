#!/usr/bin/env bash
# End to end with real Blender (issue 15 item 4): Debian's Blender (3.4, installed by tools/setup),
# headless. Builds a small scene in Blender (a 1.2 m floor with UVs, a glass sphere: Principled
# BSDF with transmission 1, IOR 1.5, roughness 0, and an off-axis point light), exports it with
# Blender's glTF exporter, bakes it with caustic-bake at a coarse voxel size (3 cm), imports the
# bake with the add-on tools/blender/caustic_vdb.py (its headless command line), renders the floor
# from above in Cycles (160x120, caustic emission only) and checks, against the grids read with
# pyopenvdb (tests/blender/e2e_blender.py):
#
#   * the rendered caustic's centroid and peak pixel are within 2 pixels (6 mm pixels: a half-voxel
#     shift is 2.5 pixels per axis) of those of L = albedo E / pi, E = max(0, -F.n) sampled from
#     the grid at the same pixels, and its power in the image within 3 % of the grid's;
#   * doubling the light's power in Blender (re-exported, re-baked) doubles the rendered caustic
#     (2 +- 0.02: the bake, the exporter's conversion and the emission are linear, and the render
#     uses the same seed, so only float rounding is left);
#   * the same through a lightmap EXR in caustic-bake's format (written here from the grid through
#     the glTF's UVs), and through caustic-bake's own lightmap (--lightmap; found by its default
#     name; its peak within one voxel, 5 pixels, of the grid's: the baker's lightmap has the
#     beams' own focus, sharper than the voxels' box average);
#   * Cycles' point light on the floor matches I cos(theta) / r^2 * albedo / pi with the I that
#     caustic-bake reads from the glTF (cd / 683), to 1 %: the add-on's emission needs no factor;
#   * a frame sequence: the sphere animated in Blender (frames 1-3), exported with its animation,
#     baked with --frames 1-3 and a lightmap per frame, imported as a volume and lightmap
#     sequence; rendered at frames 1 and 3, each frame's caustic is where that frame's grid puts
#     it (2 pixels), and the grids' caustic moved as the sphere did seen from the light (15 %);
#   * on a synthetic grid: full-float precision, Cycles shows the moved volume where OpenVDB has
#     the voxels (0.05 h), and not moved it is off by +h/2; Geometry Nodes' Volume to Mesh (on the
#     volume, and the add-on's helper) lands where OpenVDB's own mesher does (0.01 h).
#
# Exit status 77 (ctest: skipped) when blender is not installed. About 45 s on 2 cores.
# Environment: CAUSTIC_BAKE (binary); BLENDER (default blender); CAUSTIC_VDB_ADDON (default
# tools/blender/caustic_vdb.py); KEEP_TMP=1 keeps the working folder.
set -u

: "${CAUSTIC_BAKE:?set CAUSTIC_BAKE to the caustic-bake binary}"
BLENDER=${BLENDER:-blender}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(cd "$here/../.." && pwd)
ADDON=${CAUSTIC_VDB_ADDON:-$repo/tools/blender/caustic_vdb.py}
export CAUSTIC_VDB_ADDON="$ADDON"
E2E="$here/e2e_blender.py"

if ! command -v "$BLENDER" >/dev/null 2>&1; then
  echo "SKIP: $BLENDER is not installed (tools/setup installs Debian's blender)"
  exit 77
fi

tmp=$(mktemp -d "${TMPDIR:-/tmp}/caustics-blender.XXXXXX") || { echo "FAIL: mktemp -d"; exit 1; }
if [ "${KEEP_TMP:-0}" = 1 ]; then echo "working folder: $tmp"; else trap 'rm -rf "$tmp"' EXIT; fi
logs="$tmp/logs"
mkdir -p "$logs"

failures=0
cases=0
pass() { cases=$((cases + 1)); echo "PASS $1"; }
fail() {
  cases=$((cases + 1)); failures=$((failures + 1))
  echo "FAIL $1: $2"
  if [ -s "$logs/last" ]; then grep -v '^\(PASS\|FAIL\) ' "$logs/last" | tail -n 20 | sed 's/^/    log| /'; fi
}
# Blender headless: a Python error exits 1 (--python-exit-code); user preferences are not read.
run_blender() { "$BLENDER" -b --factory-startup --python-exit-code 1 "$@" >"$logs/last" 2>&1; }
# A stage's own PASS/FAIL lines count as cases.
count_stage() {
  local rc=$1 what=$2
  grep '^\(PASS\|FAIL\) ' "$logs/last"
  local p f
  p=$(grep -c '^PASS ' "$logs/last"); f=$(grep -c '^FAIL ' "$logs/last")
  cases=$((cases + p + f)); failures=$((failures + f))
  if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then fail "$what" "exit status $rc"; fi
}
finish() {
  echo "$cases cases, $failures failures"
  [ "$failures" -eq 0 ] || exit 1
  exit 0
}

if ! run_blender --python-expr 'import pyopenvdb, numpy'; then
  fail "Blender's Python imports pyopenvdb and numpy" "python3-openvdb / python3-numpy missing? (tools/setup)"
  finish
fi

# 1. The scene, built and exported by Blender.
rc=0; run_blender --python "$E2E" -- scene "$tmp" || rc=$?
count_stage "$rc" "scene stage"
[ -f "$tmp/scene_1.gltf" ] && [ -f "$tmp/scene_2.gltf" ] && [ -f "$tmp/scene.blend" ] || { fail "scene" "no glTF or .blend written"; finish; }

# 2. Bakes: the light, and the light doubled; and one with caustic-bake's lightmap of the floor.
for i in 1 2; do
  rc=0; "$CAUSTIC_BAKE" "$tmp/scene_$i.gltf" -o "$tmp/bake_$i.vdb" --voxel-size 0.03 -q >"$logs/last" 2>&1 || rc=$?
  if [ "$rc" -ne 0 ] || [ ! -s "$tmp/bake_$i.vdb" ]; then fail "bake scene_$i.gltf" "exit status $rc"; finish; fi
done
pass "bake the exported scenes (voxel size 3 cm)"
baker_lightmap=0
if true; then  # caustic-bake's own lightmap (bake/lightmap.h)
  rc=0
  "$CAUSTIC_BAKE" "$tmp/scene_1.gltf" -o "$tmp/bake_lm.vdb" --voxel-size 0.03 -q --lightmap Floor/0 \
    --lightmap-resolution 256 >"$logs/last" 2>&1 || rc=$?
  if [ "$rc" -ne 0 ] || [ ! -s "$tmp/bake_lm.lightmap.Floor_0.exr" ]; then
    fail "bake with --lightmap Floor/0" "exit status $rc, or no bake_lm.lightmap.Floor_0.exr"
  else
    pass "bake with --lightmap Floor/0 (bake_lm.lightmap.Floor_0.exr)"
    baker_lightmap=1
  fi
else
  echo "SKIP caustic-bake's own lightmap: caustic-bake --help does not list --lightmap"
fi

# 3. Imports with the add-on's headless command line, saved as .blend files.
import_case() {  # NAME VDB ARGS...
  local name=$1 vdb=$2; shift 2
  local rc=0
  run_blender "$tmp/scene.blend" --python "$ADDON" -- --vdb "$vdb" --save "$tmp/imp_$name.blend" "$@" || rc=$?
  if [ "$rc" -ne 0 ] || [ ! -f "$tmp/imp_$name.blend" ]; then
    fail "import ($name) with the add-on" "exit status $rc"; return 1
  fi
  pass "import ($name) with the add-on: $(grep 'receiver Floor' "$logs/last" | sed 's/^caustic_vdb: //')"
  checks+=("$name=$tmp/imp_$name.blend:$vdb")
}
checks=()
import_case vertex "$tmp/bake_1.vdb" --receiver Floor/0 --subdivide 0.005 --no-auto-lightmaps
import_case vertex_double "$tmp/bake_2.vdb" --receiver Floor/0 --subdivide 0.005 --no-auto-lightmaps
rc=0; /usr/bin/python3 "$E2E" lightmap "$tmp/bake_1.vdb" "$tmp/scene_1.gltf" "$tmp/lightmap_floor.exr" >"$logs/last" 2>&1 || rc=$?
if [ "$rc" -ne 0 ]; then fail "write a lightmap in caustic-bake's format" "exit status $rc"
else import_case lightmap "$tmp/bake_1.vdb" --lightmap "$tmp/lightmap_floor.exr"; fi
if [ "$baker_lightmap" = 1 ]; then
  import_case baker_lightmap "$tmp/bake_lm.vdb"  # its lightmap found beside it, by its default name
  grep -q 'lightmap bake_lm.lightmap.Floor_0.exr' "$logs/last" || fail "the baker's lightmap picked up by its default name" "$(grep receiver "$logs/last")"
fi

rc=0; run_blender "$tmp/scene.blend" --python "$ADDON" -- --vdb "$tmp/bake_1.vdb" --receiver Nowhere || rc=$?
if [ "$rc" -eq 1 ] && grep -q "receiver 'Nowhere'" "$logs/last"; then pass "an unknown receiver exits 1 naming it"
else fail "an unknown receiver exits 1 naming it" "exit status $rc"; fi

# The add-on installed as Preferences > Add-ons does (into a user scripts folder of our own).
rc=0
BLENDER_USER_SCRIPTS="$tmp/user_scripts" BLENDER_USER_CONFIG="$tmp/user_config" \
  run_blender "$tmp/scene.blend" --python "$E2E" -- install "$tmp/bake_1.vdb" || rc=$?
count_stage "$rc" "install stage"

# The bake button (export, caustic-bake with JSON progress, import in place; cancel; stale).
rc=0; run_blender --python "$E2E" -- button "$tmp" || rc=$?
count_stage "$rc" "button stage"

# A frame sequence (issue 29 item 6): the sphere animated in Blender, exported with its animation,
# baked with --frames and a lightmap per frame, imported (from its middle frame) as a volume and
# lightmap sequence, rendered at frames 1 and 3.
rc=0; run_blender --python "$E2E" -- sequence_scene "$tmp" || rc=$?
count_stage "$rc" "sequence scene stage"
if [ -f "$tmp/anim.gltf" ] && [ -f "$tmp/anim.blend" ]; then
  rc=0
  "$CAUSTIC_BAKE" "$tmp/anim.gltf" --frames 1-3 --fps 24 -o "$tmp/anim.####.vdb" --voxel-size 0.03 -q \
    --lightmap Floor/0 --lightmap-resolution 256 >"$logs/last" 2>&1 || rc=$?
  if [ "$rc" -ne 0 ] || [ ! -s "$tmp/anim.0003.vdb" ] || [ ! -s "$tmp/anim.lightmap.Floor_0.0003.exr" ]; then
    fail "bake anim.gltf --frames 1-3 with --lightmap Floor/0" "exit status $rc, or no anim.0003.vdb / anim.lightmap.Floor_0.0003.exr"
  else
    pass "bake anim.gltf --frames 1-3 with --lightmap Floor/0 (anim.0001-0003.vdb and their lightmaps)"
    rc=0
    run_blender "$tmp/anim.blend" --python "$ADDON" -- --vdb "$tmp/anim.0002.vdb" --save "$tmp/imp_seq.blend" || rc=$?
    if [ "$rc" -ne 0 ] || ! grep -q 'sequence of frames 1-3' "$logs/last" \
        || ! grep -q 'receiver Floor: lightmap sequence anim.lightmap.Floor_0.0002.exr, frames 1-3' "$logs/last"; then
      fail "import the sequence with the add-on (from its middle frame)" "exit status $rc; $(grep caustic_vdb "$logs/last" | head -n 3)"
    else
      pass "import the sequence with the add-on: $(grep 'sequence of frames\|receiver Floor' "$logs/last" | sed 's/^caustic_vdb: //' | tr '\n' ';')"
      rc=0; run_blender --python "$E2E" -- sequence "$tmp" "$tmp/anim.####.vdb" || rc=$?
      count_stage "$rc" "sequence stage"
    fi
  fi
fi

# 4. Renders and checks.
rc=0; run_blender --python "$E2E" -- check "$tmp" "${checks[@]}" || rc=$?
count_stage "$rc" "check stage"
finish
