#!/usr/bin/env bash
# Bad input (issue section 2 / acceptance (c)): every broken scene, a missing scene file, a missing
# output folder and a missing or corrupt caustics file must stop caustic-bake / caustic-render with
# a message on stderr that names the file, the place (line or JSON pointer) and what was expected,
# exit non-zero, and leave no output file (and no temporary file) behind. Issue 12 added the
# hostile cases: 10^5 nested arrays (a stack overflow before), intensities whose grids overflow
# 32-bit floats, voxel sizes OpenVDB refuses (after the whole bake before), and OBJ coordinates
# that tinyobjloader reads as 0 (nan, inf, hex floats). Output safety is tests/cli/output_safety.sh.
#
# Environment: CAUSTIC_BAKE, CAUSTIC_RENDER (binaries), CAUSTICS_DATA_DIR (unused here: the scene
# is written inline so that the line numbers asserted below are known).
set -u

: "${CAUSTIC_BAKE:?set CAUSTIC_BAKE to the caustic-bake binary}"
: "${CAUSTIC_RENDER:?set CAUSTIC_RENDER to the caustic-render binary}"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/caustics-bad-input.XXXXXX") || { echo "FAIL: mktemp -d"; exit 1; }
trap 'rm -rf "$tmp"' EXIT

scenes="$tmp/scenes"  # the scene files (and nothing else)
out="$tmp/out"        # every output of a failing run goes here; it must stay empty
good="$tmp/good"      # the caustics file baked from the valid scene
logs="$tmp/logs"      # stdout / stderr of each run
mkdir -p "$scenes" "$out" "$good" "$logs"

failures=0
cases=0
pass() { cases=$((cases + 1)); echo "PASS $1"; }
fail() {
  cases=$((cases + 1)); failures=$((failures + 1))
  echo "FAIL $1: $2"
  if [ -s "$logs/stderr" ]; then sed 's/^/    stderr| /' "$logs/stderr" | head -n 20; fi
}

# ---------------------------------------------------------------------------------------------
# The valid scene: the flat mirror of data/scenes/flat_mirror.json, with a smaller light image and
# image so that it is quick, plus an (unused) dielectric material for the IOR cases. Line numbers
# matter: line 4 is the light.
cat >"$scenes/valid.json" <<'EOF'
{
  "version": 1,
  "lights": [
    {"name": "key", "position": [0.0, -1.5, 1.2], "intensity": 10.0, "colour": [1.0, 1.0, 1.0]}
  ],
  "materials": [
    {"name": "floor", "type": "diffuse", "albedo": [0.8, 0.8, 0.8]},
    {"name": "mirror", "type": "mirror", "reflectance": [0.95, 0.95, 0.95]},
    {"name": "glass", "type": "dielectric", "ior": 1.5}
  ],
  "shapes": [
    {"name": "floor", "type": "quad", "corner": [-2.0, -2.0, 0.0], "edge1": [4.0, 0.0, 0.0], "edge2": [0.0, 4.0, 0.0], "material": "floor"},
    {"name": "mirror", "type": "quad", "corner": [-0.3, 0.15, 0.540192379], "edge1": [0.6, 0.0, 0.0], "edge2": [0.0, -0.3, 0.519615242], "material": "mirror"}
  ],
  "camera": {
    "eye": [2.6, -2.4, 1.9],
    "look_at": [0.0, -0.25, 0.35],
    "up": [0.0, 0.0, 1.0],
    "fov_y_degrees": 40.0,
    "width": 64,
    "height": 48
  },
  "bake": {
    "bounds": {"min": [-0.85, -0.95, -0.1], "max": [0.85, 0.35, 1.1]},
    "voxel_size": 0.02,
    "light_image_resolution": 64,
    "max_specular_events": 4,
    "receiver_extension_voxels": 2
  },
  "render": {
    "max_eye_depth": 8,
    "samples_per_pixel": 1,
    "exposure": 0.0
  }
}
EOF

# variant NAME SED-SCRIPT: writes $scenes/NAME.json, the valid scene edited by SED-SCRIPT.
generator_ok=1
variant() {
  sed -e "$2" "$scenes/valid.json" >"$scenes/$1.json"
  if cmp -s "$scenes/valid.json" "$scenes/$1.json"; then
    echo "the edit for '$1' did not change the scene"
    generator_ok=0
  fi
}

# The output folder (and the scene folder) must hold nothing new; $1 lists allowed scene names.
leftovers() {
  local found
  found=$(ls -A "$out")
  if [ -n "$found" ]; then echo "left behind in the output folder: $(echo $found)"; fi
  found=$(cd "$scenes" && ls -A | grep -v -x -F -f "$tmp/scene-list" || true)
  if [ -n "$found" ]; then echo "new files in the scene folder: $(echo $found)"; fi
  found=$(cd "$tmp" && ls -A | grep -v -x -e scenes -e out -e good -e logs -e scene-list || true)
  if [ -n "$found" ]; then echo "new files in the temporary folder: $(echo $found)"; fi
}

# expect_failure NAME FRAGMENT... -- COMMAND...: COMMAND must exit non-zero (not by a signal),
# print every FRAGMENT (fixed strings) on stderr and leave nothing behind.
expect_failure() {
  local name=$1; shift
  local frags=()
  while [ $# -gt 0 ] && [ "$1" != "--" ]; do frags+=("$1"); shift; done
  shift
  local rc=0
  "$@" >"$logs/stdout" 2>"$logs/stderr" </dev/null || rc=$?
  local problems=()
  if [ "$rc" -eq 0 ]; then
    problems+=("exit status 0, expected non-zero")
  elif [ "$rc" -ge 128 ]; then
    problems+=("killed by signal $((rc - 128)) (exit status $rc)")
  fi
  local f
  for f in "${frags[@]}"; do
    grep -q -F -- "$f" "$logs/stderr" || problems+=("stderr lacks '$f'")
  done
  local left
  left=$(leftovers)
  if [ -n "$left" ]; then problems+=("$left"); fi
  rm -rf "${out:?}"/* "$out"/.[!.]* 2>/dev/null  # so that one failure does not spill into the next
  if [ ${#problems[@]} -eq 0 ]; then
    pass "$name (exit $rc)"
  else
    local IFS=';'
    fail "$name (exit $rc)" "${problems[*]}"
  fi
}

bake_args=(-o "$out/out.vdb" --stats "$out/out.json" --quiet)

# ---------------------------------------------------------------------------------------------
# 0. The valid scene bakes (so that the cases below can fail for the right reason).
rc=0
"$CAUSTIC_BAKE" "$scenes/valid.json" -o "$good/good.vdb" --stats "$good/good.json" --quiet \
  >"$logs/stdout" 2>"$logs/stderr" || rc=$?
if [ "$rc" -ne 0 ]; then
  fail "valid scene bakes" "exit status $rc"
elif [ ! -s "$good/good.vdb" ] || [ ! -s "$good/good.json" ]; then
  fail "valid scene bakes" "exit 0 but $good/good.vdb or good.json is missing or empty"
else
  pass "valid scene bakes"
fi
rc=0
"$CAUSTIC_RENDER" "$scenes/valid.json" --caustics "$good/good.vdb" -o "$out/img.exr" \
  --png "$out/img.png" --quiet >"$logs/stdout" 2>"$logs/stderr" || rc=$?
if [ "$rc" -ne 0 ]; then
  fail "valid scene renders" "exit status $rc"
elif [ ! -s "$out/img.exr" ] || [ ! -s "$out/img.png" ]; then
  fail "valid scene renders" "exit 0 but the EXR or PNG is missing or empty"
else
  pass "valid scene renders"
fi
rm -rf "${out:?}"/* "$out"/.[!.]* 2>/dev/null

# ---------------------------------------------------------------------------------------------
# 1. The broken scenes.
variant malformed     's/"intensity": 10.0, "colour"/"intensity": 10.0 "colour"/'    # missing comma, line 4
variant nan_literal   's/"intensity": 10.0/"intensity": NaN/'                        # not JSON, line 4
variant unknown_key   's/"intensity": 10.0,/"intensity": 10.0, "intnsity": 3.0,/'
variant wrong_type    's/"voxel_size": 0.02/"voxel_size": "0.02"/'
variant neg_intensity 's/"intensity": 10.0/"intensity": -3/'
variant ior_zero      's/"ior": 1.5/"ior": 0/'
variant ior_negative  's/"ior": 1.5/"ior": -1/'
variant inf_number    's/"intensity": 10.0/"intensity": 1e999/'
variant neg_inf       's/"voxel_size": 0.02/"voxel_size": -1e999/'
variant missing_mesh  's|"material": "mirror"}$|"material": "mirror"},\n    {"name": "blob", "type": "mesh", "file": "no_such.obj", "material": "floor"}|'
variant voxel_zero    's/"voxel_size": 0.02/"voxel_size": 0/'
variant voxel_negative 's/"voxel_size": 0.02/"voxel_size": -0.01/'
variant grid_too_large 's/"bounds": {[^}]*}/"bounds": {"min": [-1000, -1000, -1000], "max": [1000, 1000, 1000]}/; s/"voxel_size": 0.02/"voxel_size": 0.001/'
# Issue 12: hostile inputs that used to crash, bake infinities, read NaN as 0 or fail after the bake.
variant huge_intensity 's/"intensity": 10.0/"intensity": 1e300/'
variant huge_colour   's/"intensity": 10.0, "colour": \[1.0, 1.0, 1.0\]/"intensity": 1e29, "colour": [1.0, 20.0, 1.0]/'
variant voxel_tiny    's/"voxel_size": 0.02/"voxel_size": 1e-7/'
variant voxel_index   's/"bounds": {[^}]*}/"bounds": {"min": [-100000, -1, -1], "max": [1, 1, 1]}/; s/"voxel_size": 0.02/"voxel_size": 2e-5/'
variant band_huge     's/"receiver_extension_voxels": 2/"receiver_extension_voxels": 2, "narrow_band_voxels": 1e300/'
printf 'v 0 0 0\nv 1 0 0\nv nan 0.5 0.5\nf 1 2 3\n' >"$scenes/nan.obj"
printf 'v 0 0 0\nv 1 0 0\nv 0x1p3 0.5 0.5\nf 1 2 3\n' >"$scenes/hex.obj"
printf 'v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n' >"$scenes/inf.obj"
for m in nan hex inf; do
  variant "mesh_$m" "s|\"material\": \"mirror\"}\$|\"material\": \"mirror\"},\\n    {\"name\": \"blob\", \"type\": \"mesh\", \"file\": \"$m.obj\", \"material\": \"floor\"}|"
done
# 10^5 nested arrays (used to overflow the stack while the message printed the value).
{ printf '{"version": 1, "lights": '; head -c 100000 /dev/zero | tr '\0' '['; head -c 100000 /dev/zero | tr '\0' ']'; printf '}\n'; } >"$scenes/deep.json"
(cd "$scenes" && ls -A) >"$tmp/scene-list"
if [ "$generator_ok" -eq 1 ]; then pass "scene generator"; else fail "scene generator" "see above"; fi

s="$scenes"
expect_failure "bake: malformed JSON (missing comma, line 4)" \
  "$s/malformed.json:4:" "malformed JSON" "expected '}'" \
  -- "$CAUSTIC_BAKE" "$s/malformed.json" "${bake_args[@]}"
expect_failure "bake: NaN literal (line 4)" \
  "$s/nan_literal.json:4:" "malformed JSON" "invalid literal" \
  -- "$CAUSTIC_BAKE" "$s/nan_literal.json" "${bake_args[@]}"
expect_failure "bake: unknown key" \
  "$s/unknown_key.json: /lights/0/intnsity: unknown key \"intnsity\"" \
  'did you mean "intensity"' "allowed keys: name, type, position, intensity" \
  -- "$CAUSTIC_BAKE" "$s/unknown_key.json" "${bake_args[@]}"
expect_failure "bake: wrong type (string for a number)" \
  "$s/wrong_type.json: /bake/voxel_size: expected a number > 0" 'got "0.02"' \
  -- "$CAUSTIC_BAKE" "$s/wrong_type.json" "${bake_args[@]}"
expect_failure "bake: negative intensity" \
  "$s/neg_intensity.json: /lights/0/intensity: expected a number >= 0" "got -3" \
  -- "$CAUSTIC_BAKE" "$s/neg_intensity.json" "${bake_args[@]}"
expect_failure "bake: ior 0" \
  "$s/ior_zero.json: /materials/2/ior: expected a number > 0" "(index of refraction), got 0" \
  -- "$CAUSTIC_BAKE" "$s/ior_zero.json" "${bake_args[@]}"
expect_failure "bake: ior -1" \
  "$s/ior_negative.json: /materials/2/ior: expected a number > 0" "(index of refraction), got -1" \
  -- "$CAUSTIC_BAKE" "$s/ior_negative.json" "${bake_args[@]}"
expect_failure "bake: 1e999 (overflows to Inf)" \
  "$s/inf_number.json: /lights/0/intensity: expected a finite number" "got 1e999" \
  -- "$CAUSTIC_BAKE" "$s/inf_number.json" "${bake_args[@]}"
expect_failure "bake: -1e999 (overflows to -Inf)" \
  "$s/neg_inf.json: /bake/voxel_size: expected a finite number" "got -1e999" \
  -- "$CAUSTIC_BAKE" "$s/neg_inf.json" "${bake_args[@]}"
expect_failure "bake: missing mesh file" \
  "$s/missing_mesh.json: /shapes/2/file: cannot open mesh 'no_such.obj'" "(resolved to $s/no_such.obj)" \
  -- "$CAUSTIC_BAKE" "$s/missing_mesh.json" "${bake_args[@]}"
expect_failure "bake: voxel_size 0" \
  "$s/voxel_zero.json: /bake/voxel_size: expected a number > 0" "got 0" \
  -- "$CAUSTIC_BAKE" "$s/voxel_zero.json" "${bake_args[@]}"
expect_failure "bake: voxel_size -0.01" \
  "$s/voxel_negative.json: /bake/voxel_size: expected a number > 0" "got -0.01" \
  -- "$CAUSTIC_BAKE" "$s/voxel_negative.json" "${bake_args[@]}"
# The estimate must be refused before anything is allocated, naming the scene, the setting to
# change and the estimate in GiB.
expect_failure "bake: grid too large" \
  "$s/grid_too_large.json" "too large" "GiB" "bake.voxel_size" "bake.memory_limit_gib" \
  -- "$CAUSTIC_BAKE" "$s/grid_too_large.json" "${bake_args[@]}"
expect_failure "bake: intensity 1e300 (would bake infinite grids)" \
  "$s/huge_intensity.json: /lights/0/intensity: expected a number in [0, 1e+30] (W/sr;" "32-bit floats" "got 1e+300" \
  -- "$CAUSTIC_BAKE" "$s/huge_intensity.json" "${bake_args[@]}"
expect_failure "bake: intensity times colour above 1e30" \
  "$s/huge_colour.json: /lights/0/colour/1: expected a number in [0, 1e+30]" "with intensity 1e+29" \
  -- "$CAUSTIC_BAKE" "$s/huge_colour.json" "${bake_args[@]}"
expect_failure "bake: voxel_size 1e-7 (OpenVDB's transform refuses it)" \
  "$s/voxel_tiny.json: /bake/voxel_size: expected a number >= 1.5e-05" "got 1e-07" \
  -- "$CAUSTIC_BAKE" "$s/voxel_tiny.json" "${bake_args[@]}"
expect_failure "bake: voxel indices beyond 2^30" \
  "$s/voxel_index.json: /bake/voxel_size: expected a voxel size that keeps voxel indices within OpenVDB's range" \
  "with the bounds reaching 100000" \
  -- "$CAUSTIC_BAKE" "$s/voxel_index.json" "${bake_args[@]}"
expect_failure "bake: narrow_band_voxels 1e300" \
  "$s/band_huge.json: /bake/narrow_band_voxels: expected a number in [0, 1e6]" \
  -- "$CAUSTIC_BAKE" "$s/band_huge.json" "${bake_args[@]}"
expect_failure "bake: OBJ vertex 'nan'" \
  "$s/mesh_nan.json: /shapes/2/file: cannot read mesh 'nan.obj' (resolved to $s/nan.obj)" \
  "line 3: vertex position coordinate 'nan' is not a finite decimal number" \
  -- "$CAUSTIC_BAKE" "$s/mesh_nan.json" "${bake_args[@]}"
expect_failure "bake: OBJ vertex hex float" \
  "$s/mesh_hex.json: /shapes/2/file: cannot read mesh 'hex.obj'" "line 3: vertex position coordinate '0x1p3'" \
  -- "$CAUSTIC_BAKE" "$s/mesh_hex.json" "${bake_args[@]}"
expect_failure "bake: OBJ vertex 'inf'" \
  "$s/mesh_inf.json: /shapes/2/file: cannot read mesh 'inf.obj'" "line 3: vertex position coordinate 'inf'" \
  -- "$CAUSTIC_BAKE" "$s/mesh_inf.json" "${bake_args[@]}"
expect_failure "bake: 10^5 nested arrays (no stack overflow)" \
  "$s/deep.json: /lights/0/0/0/0" "nested deeper than 64 levels" \
  -- "$CAUSTIC_BAKE" "$s/deep.json" "${bake_args[@]}"
if [ "$(wc -c <"$logs/stderr")" -gt 1000 ]; then
  fail "bake: 10^5 nested arrays: short message" "stderr has $(wc -c <"$logs/stderr") bytes"
else
  pass "bake: 10^5 nested arrays: short message"
fi
expect_failure "bake: missing scene file" \
  "$s/no_such_scene.json: cannot open scene file" \
  -- "$CAUSTIC_BAKE" "$s/no_such_scene.json" "${bake_args[@]}"
expect_failure "bake: output folder does not exist" \
  "$tmp/no_such_folder/out.vdb: cannot write" "'$tmp/no_such_folder' does not exist" \
  -- "$CAUSTIC_BAKE" "$s/valid.json" -o "$tmp/no_such_folder/out.vdb" --stats "$out/out.json" --quiet
expect_failure "bake: stats folder does not exist" \
  "$tmp/no_such_folder/out.json: cannot write" \
  -- "$CAUSTIC_BAKE" "$s/valid.json" -o "$out/out.vdb" --stats "$tmp/no_such_folder/out.json" --quiet

# ---------------------------------------------------------------------------------------------
# 2. caustic-render loads the same scenes, and the caustics file.
render_args=(--caustics "$good/good.vdb" -o "$out/img.exr" --png "$out/img.png" --quiet)
expect_failure "render: malformed JSON (line 4)" \
  "$s/malformed.json:4:" "malformed JSON" \
  -- "$CAUSTIC_RENDER" "$s/malformed.json" "${render_args[@]}"
expect_failure "render: negative intensity" \
  "$s/neg_intensity.json: /lights/0/intensity: expected a number >= 0" "got -3" \
  -- "$CAUSTIC_RENDER" "$s/neg_intensity.json" "${render_args[@]}"
expect_failure "render: unknown key" \
  "$s/unknown_key.json: /lights/0/intnsity: unknown key \"intnsity\"" \
  -- "$CAUSTIC_RENDER" "$s/unknown_key.json" "${render_args[@]}"
expect_failure "render: missing mesh file" \
  "$s/missing_mesh.json: /shapes/2/file: cannot open mesh 'no_such.obj'" \
  -- "$CAUSTIC_RENDER" "$s/missing_mesh.json" "${render_args[@]}"
expect_failure "render: 10^5 nested arrays (no stack overflow)" \
  "$s/deep.json: /lights/0/0/0/0" "nested deeper than 64 levels" \
  -- "$CAUSTIC_RENDER" "$s/deep.json" "${render_args[@]}"
expect_failure "render: OBJ vertex 'nan'" \
  "$s/mesh_nan.json: /shapes/2/file: cannot read mesh 'nan.obj'" "line 3:" \
  -- "$CAUSTIC_RENDER" "$s/mesh_nan.json" "${render_args[@]}"
expect_failure "render: missing scene file" \
  "$s/no_such_scene.json: cannot open scene file" \
  -- "$CAUSTIC_RENDER" "$s/no_such_scene.json" "${render_args[@]}"
expect_failure "render: missing caustics file" \
  "$good/no_such.vdb" "cannot open caustics file" \
  -- "$CAUSTIC_RENDER" "$s/valid.json" --caustics "$good/no_such.vdb" -o "$out/img.exr" --png "$out/img.png" --quiet
echo "this is not an OpenVDB file" >"$good/x.vdb"
expect_failure "render: corrupt caustics file (text named x.vdb)" \
  "$good/x.vdb: cannot open caustics file" \
  -- "$CAUSTIC_RENDER" "$s/valid.json" --caustics "$good/x.vdb" -o "$out/img.exr" --png "$out/img.png" --quiet

echo "bad_input: $((cases - failures)) of $cases cases passed"
if [ "$failures" -ne 0 ]; then
  echo "bad_input: $failures failure(s)"
  exit 1
fi
echo "bad_input: all cases passed"
exit 0
