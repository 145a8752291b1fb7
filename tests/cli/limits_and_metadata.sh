#!/usr/bin/env bash
# Issue 12, items 9-12 from the command line: input size caps (/dev/zero, a huge sparse scene or
# mesh), the light-image memory estimate and the working-set limit (bake.memory_limit_gib), a NUL
# byte in the scene, the exit-code table (README.md, "Exit status": 1 bad input, 2 could not
# finish) for option errors of every program, caustic-render refusing caustics baked for another
# scene (unless --force) and absurd voxel sizes in a .vdb, images too large refused up front,
# empty bakes that warn and say why, and byte-identical .vdb files for any thread count.
#
# Environment: CAUSTIC_BAKE, CAUSTIC_RENDER (binaries; the build folder of CAUSTIC_BAKE also holds
# bench/caustic-photons and bench/caustic-compare, except in the sanitizer build, which leaves
# them out: bench/CMakeLists.txt).
set -u

: "${CAUSTIC_BAKE:?set CAUSTIC_BAKE to the caustic-bake binary}"
: "${CAUSTIC_RENDER:?set CAUSTIC_RENDER to the caustic-render binary}"
build_dir=$(cd "$(dirname "$CAUSTIC_BAKE")/.." && pwd)
CAUSTIC_PHOTONS="$build_dir/bench/caustic-photons"
CAUSTIC_COMPARE="$build_dir/bench/caustic-compare"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/caustics-limits.XXXXXX") || { echo "FAIL: mktemp -d"; exit 1; }
trap 'rm -rf "$tmp"' EXIT
scenes="$tmp/scenes"; out="$tmp/out"; good="$tmp/good"; logs="$tmp/logs"
mkdir -p "$scenes" "$out" "$good" "$logs"

failures=0
cases=0
pass() { cases=$((cases + 1)); echo "PASS $1"; }
fail() {
  cases=$((cases + 1)); failures=$((failures + 1))
  echo "FAIL $1: $2"
  if [ -s "$logs/stderr" ]; then sed 's/^/    stderr| /' "$logs/stderr" | head -n 20; fi
}

# The flat mirror of tests/cli/bad_input.sh: line 4 is the light.
cat >"$scenes/valid.json" <<'JSON'
{
  "version": 1,
  "lights": [
    {"name": "key", "position": [0.0, -1.5, 1.2], "intensity": 10.0, "colour": [1.0, 1.0, 1.0]}
  ],
  "materials": [
    {"name": "floor", "type": "diffuse", "albedo": [0.8, 0.8, 0.8]},
    {"name": "mirror", "type": "mirror", "reflectance": [0.95, 0.95, 0.95]}
  ],
  "shapes": [
    {"name": "floor", "type": "quad", "corner": [-2.0, -2.0, 0.0], "edge1": [4.0, 0.0, 0.0], "edge2": [0.0, 4.0, 0.0], "material": "floor"},
    {"name": "mirror", "type": "quad", "corner": [-0.3, 0.15, 0.540192379], "edge1": [0.6, 0.0, 0.0], "edge2": [0.0, -0.3, 0.519615242], "material": "mirror"}
  ],
  "camera": {"eye": [2.6, -2.4, 1.9], "look_at": [0.0, -0.25, 0.35], "up": [0.0, 0.0, 1.0], "fov_y_degrees": 40.0, "width": 64, "height": 48},
  "bake": {
    "bounds": {"min": [-0.85, -0.95, -0.1], "max": [0.85, 0.35, 1.1]},
    "voxel_size": 0.02,
    "light_image_resolution": 64,
    "max_specular_events": 4
  },
  "render": {"max_eye_depth": 8, "samples_per_pixel": 1, "exposure": 0.0}
}
JSON
generator_ok=1
variant() {
  sed -e "$2" "$scenes/valid.json" >"$scenes/$1.json"
  if cmp -s "$scenes/valid.json" "$scenes/$1.json"; then echo "the edit for '$1' did not change the scene"; generator_ok=0; fi
}

# run_case NAME EXPECTED-STATUS FRAGMENT... -- COMMAND...: COMMAND must exit with EXPECTED-STATUS
# within 120 s and print every FRAGMENT on stderr; with a non-zero status it must leave $out empty.
# The address space is capped (8 GiB) so that a regression cannot take the machine's memory,
# except under AddressSanitizer (tools/check --sanitize sets ASAN_OPTIONS), whose shadow memory
# reserves terabytes of address space at start-up and aborts under any such cap.
vm_cap=8388608
[ -n "${ASAN_OPTIONS:-}" ] && vm_cap=unlimited
run_case() {
  local name=$1 want=$2; shift 2
  local frags=()
  while [ $# -gt 0 ] && [ "$1" != "--" ]; do frags+=("$1"); shift; done
  shift
  local rc=0
  (ulimit -v "$vm_cap"; exec timeout 120 "$@") >"$logs/stdout" 2>"$logs/stderr" </dev/null || rc=$?
  local problems=()
  [ "$rc" -eq "$want" ] || problems+=("exit status $rc, expected $want")
  local f
  for f in "${frags[@]}"; do grep -q -F -- "$f" "$logs/stderr" || problems+=("stderr lacks '$f'"); done
  if [ "$want" -ne 0 ] && [ -n "$(ls -A "$out")" ]; then problems+=("left behind: $(ls -A "$out" | tr '\n' ' ')"); fi
  if [ ${#problems[@]} -eq 0 ]; then pass "$name (exit $rc)"; else local IFS=';'; fail "$name (exit $rc)" "${problems[*]}"; fi
  [ "$want" -ne 0 ] && rm -rf "${out:?}"/* "$out"/.[!.]* 2>/dev/null
  return 0
}
bake_args=(-o "$out/out.vdb" --stats "$out/out.json" --quiet)
s="$scenes"

# ---------------------------------------------------------------------------------------------
# 1. Exit codes of option errors (CLI11 used to exit 105 / 106 from the option parser).
run_case "bake --threads -1" 1 "caustic-bake: error:" "--threads" -- "$CAUSTIC_BAKE" "$s/valid.json" "${bake_args[@]}" --threads -1
run_case "bake --no-such-option" 1 "caustic-bake: error:" -- "$CAUSTIC_BAKE" "$s/valid.json" "${bake_args[@]}" --no-such-option
run_case "bake without -o" 1 "caustic-bake: error:" -- "$CAUSTIC_BAKE" "$s/valid.json"
run_case "bake --help" 0 -- "$CAUSTIC_BAKE" --help
run_case "render --threads -1" 1 "caustic-render: error:" "--threads" -- "$CAUSTIC_RENDER" "$s/valid.json" --no-caustics -o "$out/i.exr" --threads -1
if [ -x "$CAUSTIC_PHOTONS" ] && [ -x "$CAUSTIC_COMPARE" ]; then
  run_case "caustic-photons --threads -1" 1 "caustic-photons: error:" "--threads" \
    -- "$CAUSTIC_PHOTONS" "$s/valid.json" -o "$out/p.vdb" --photons 10 --threads -1
  run_case "caustic-compare --threads -1" 1 "caustic-compare: error:" "--threads" \
    -- "$CAUSTIC_COMPARE" "$s/a.vdb" "$s/b.vdb" --threads -1
elif [ -n "${ASAN_OPTIONS:-}" ]; then
  echo "skip: caustic-photons, caustic-compare (the sanitizer build leaves the benchmark programs out)"
else
  fail "caustic-photons, caustic-compare" "not built in $build_dir/bench"
fi

# ---------------------------------------------------------------------------------------------
# 2. Inputs: devices, files over the caps, a NUL byte.
run_case "bake: /dev/zero as the scene" 1 "/dev/zero: cannot open scene file: is not a regular file" \
  -- "$CAUSTIC_BAKE" /dev/zero "${bake_args[@]}"
{ cat "$s/valid.json"; } >"$s/big.json"
truncate -s $((64 * 1024 * 1024 + 1)) "$s/big.json"  # sparse
run_case "bake: scene file over 64 MiB" 1 "$s/big.json: scene file refused" "over the 64 MiB limit for scene files" \
  -- "$CAUSTIC_BAKE" "$s/big.json" "${bake_args[@]}"
variant mesh_zero 's|"material": "mirror"}$|"material": "mirror"},\n    {"name": "blob", "type": "mesh", "file": "/dev/zero", "material": "floor"}|'
run_case "bake: /dev/zero as a mesh" 1 "$s/mesh_zero.json: /shapes/2/file: cannot open mesh '/dev/zero'" "is not a regular file" \
  -- "$CAUSTIC_BAKE" "$s/mesh_zero.json" "${bake_args[@]}"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' >"$s/huge.obj"
truncate -s $((2 * 1024 * 1024 * 1024 + 1)) "$s/huge.obj"  # sparse
variant mesh_huge 's|"material": "mirror"}$|"material": "mirror"},\n    {"name": "blob", "type": "mesh", "file": "huge.obj", "material": "floor"}|'
run_case "bake: OBJ file over 2 GiB" 1 "$s/mesh_huge.json: /shapes/2/file: cannot read mesh 'huge.obj'" "over the 2 GiB limit for OBJ files" \
  -- "$CAUSTIC_BAKE" "$s/mesh_huge.json" "${bake_args[@]}"
rm -f "$s/huge.obj" "$s/big.json"
# A NUL byte before "intensity" on line 4 (column 70).
sed -e 's/"intensity"/\x00"intensity"/' "$s/valid.json" >"$s/nul.json"
column=$(($(sed -n 4p "$s/valid.json" | grep -b -o '"intensity"' | cut -d: -f1) + 1))
run_case "bake: NUL byte in the scene" 1 "$s/nul.json:4:$column: malformed JSON: a NUL byte" \
  -- "$CAUSTIC_BAKE" "$s/nul.json" "${bake_args[@]}"
run_case "render: NUL byte in the scene" 1 "$s/nul.json:4:$column: malformed JSON: a NUL byte" \
  -- "$CAUSTIC_RENDER" "$s/nul.json" --no-caustics -o "$out/i.exr" --quiet

# ---------------------------------------------------------------------------------------------
# 3. Memory: the light-image estimate (the issue's 4096 / level 8 passed 13 GB before it was
# killed) and the working set while running (a limit below what any bake's process holds).
variant light_image_huge 's/"light_image_resolution": 64,/"light_image_resolution": 4096, "light_image_max_level": 8,/'
run_case "bake: light image 4096 at level 8 (estimate refused)" 2 \
  "$s/light_image_huge.json: /bake: the light image is too large" "bake.light_image_max_level 8" "GiB, over the limit of 8 GiB (bake.memory_limit_gib)" "upper bound" \
  -- "$CAUSTIC_BAKE" "$s/light_image_huge.json" "${bake_args[@]}"
variant working_set 's/"voxel_size": 0.02,/"voxel_size": 0.04, "memory_limit_gib": 0.03,/'
run_case "bake: working set over bake.memory_limit_gib" 2 \
  "$s/working_set.json: the working set (resident memory) reached" "GiB while building the light image, over the limit of 0.03 GiB (bake.memory_limit_gib)" \
  -- "$CAUSTIC_BAKE" "$s/working_set.json" "${bake_args[@]}"

# ---------------------------------------------------------------------------------------------
# 4. Empty bakes succeed but say why the grid is empty.
variant no_specular 's/"material": "mirror"}/"material": "floor"}/'
run_case "bake: no specular shape (warning)" 0 "caustic-bake: warning: $s/no_specular.json: the grids are empty" "no mirror or dielectric shape" \
  -- "$CAUSTIC_BAKE" "$s/no_specular.json" -o "$good/empty1.vdb" --quiet
variant no_receiver '/"name": "floor", "type": "quad"/d'
run_case "bake: no diffuse receiver (warning)" 0 "the grids are empty" "no diffuse surface to receive the caustics" \
  -- "$CAUSTIC_BAKE" "$s/no_receiver.json" -o "$good/empty2.vdb" --quiet
variant bounds_away 's/"bounds": {[^}]*}/"bounds": {"min": [10, 10, 10], "max": [11, 11, 11]}/'
run_case "bake: bounds away from the geometry (warning)" 0 "the grids are empty" "bake.bounds (10, 10, 10) - (11, 11, 11) do not meet the scene's shapes" \
  -- "$CAUSTIC_BAKE" "$s/bounds_away.json" -o "$good/empty3.vdb" --quiet
run_case "bake: a caustic is no warning" 0 -- "$CAUSTIC_BAKE" "$s/valid.json" -o "$good/good.vdb" --quiet
if grep -q warning "$logs/stderr"; then fail "bake: valid scene warns" "$(cat "$logs/stderr")"; else pass "bake: valid scene does not warn"; fi
for f in empty1 empty2 empty3 good; do [ -s "$good/$f.vdb" ] || fail "bake: $f.vdb" "not written"; done

# ---------------------------------------------------------------------------------------------
# 5. The same bytes for any thread count and on every run (the file UUID is derived from the content).
run_case "bake: --threads 1" 0 -- "$CAUSTIC_BAKE" "$s/valid.json" -o "$good/t1.vdb" --quiet --threads 1
run_case "bake: --threads 2" 0 -- "$CAUSTIC_BAKE" "$s/valid.json" -o "$good/t2.vdb" --quiet --threads 2
if cmp -s "$good/t1.vdb" "$good/t2.vdb" && cmp -s "$good/t1.vdb" "$good/good.vdb"; then
  pass "bake: byte-identical .vdb files for 1, 2 and all threads"
else
  fail "bake: byte-identical .vdb files" "$(cmp "$good/t1.vdb" "$good/t2.vdb"; cmp "$good/t1.vdb" "$good/good.vdb")"
fi

# ---------------------------------------------------------------------------------------------
# 6. caustic-render: caustics from another scene, absurd voxel sizes, images too large.
render_args=(--caustics "$good/good.vdb" -o "$out/img.exr" --png "$out/img.png" --quiet)
run_case "render: the scene it was baked from" 0 -- "$CAUSTIC_RENDER" "$s/valid.json" "${render_args[@]}"
rm -rf "${out:?}"/*
variant camera_only 's/"width": 64, "height": 48/"width": 32, "height": 24/'
run_case "render: another camera is the same scene" 0 -- "$CAUSTIC_RENDER" "$s/camera_only.json" "${render_args[@]}"
rm -rf "${out:?}"/*
variant other_voxel 's/"voxel_size": 0.02/"voxel_size": 0.04/'
run_case "render: caustics baked at another voxel size" 1 "$good/good.vdb: baked for another scene" \
  "caustic_voxel_size is 0.02 in $good/good.vdb (baked from $s/valid.json), but /bake/voxel_size is 0.04 in $s/other_voxel.json" "--force" \
  -- "$CAUSTIC_RENDER" "$s/other_voxel.json" "${render_args[@]}"
variant other_bounds 's/"max": \[0.85, 0.35, 1.1\]/"max": [0.95, 0.35, 1.1]/'
run_case "render: caustics baked for other bounds" 1 "caustic_bounds_min/max are" "but /bake/bounds is" \
  -- "$CAUSTIC_RENDER" "$s/other_bounds.json" "${render_args[@]}"
variant other_light 's/"intensity": 10.0/"intensity": 12.0/'
run_case "render: caustics baked for another light" 1 "caustic_scene_hash is fnv1a64:" "$s/other_light.json hashes to fnv1a64:" \
  -- "$CAUSTIC_RENDER" "$s/other_light.json" "${render_args[@]}"
run_case "render: --force renders with a warning" 0 "caustic-render: warning (--force): caustic_voxel_size is 0.02" \
  -- "$CAUSTIC_RENDER" "$s/other_voxel.json" "${render_args[@]}" --force
[ -s "$out/img.exr" ] && pass "render: --force wrote the image" || fail "render: --force" "no image"
rm -rf "${out:?}"/*
# Voxel sizes no bake writes: every stored 0.02 (the transforms and caustic_voxel_size) replaced.
for bad in nan 0 -0.02 1e-9 inf; do
  python3 - "$good/good.vdb" "$good/bad.vdb" "$bad" <<'PY' || fail "patch voxel size $bad" "python3 failed"
import struct, sys
data = open(sys.argv[1], "rb").read()
old = struct.pack("<d", 0.02)
if data.count(old) < 4: sys.exit("expected the voxel size in three transforms and the metadata, found %d" % data.count(old))
open(sys.argv[2], "wb").write(data.replace(old, struct.pack("<d", float(sys.argv[3]))))
PY
  run_case "render: a .vdb with voxel size $bad" 1 "$good/bad.vdb" "voxel size" \
    -- "$CAUSTIC_RENDER" "$s/valid.json" --caustics "$good/bad.vdb" -o "$out/img.exr" --quiet --force
done
run_case "render: --width 65536" 1 "caustic-render: error:" "--width" \
  -- "$CAUSTIC_RENDER" "$s/valid.json" "${render_args[@]}" --width 65536
run_case "render: --width 16384 (16384 x 12288 pixels)" 1 "--width/--height: an image of 16384 x 12288 = 201326592 pixels is over the limit of 67108864 pixels" \
  -- "$CAUSTIC_RENDER" "$s/valid.json" "${render_args[@]}" --width 16384

if [ "$generator_ok" -eq 1 ]; then pass "scene generator"; else fail "scene generator" "see above"; fi
echo "limits_and_metadata: $((cases - failures)) of $cases cases passed"
if [ "$failures" -ne 0 ]; then echo "limits_and_metadata: $failures failure(s)"; exit 1; fi
echo "limits_and_metadata: all cases passed"
exit 0
