#!/usr/bin/env bash
# glTF input and NanoVDB export from the command line (issue 15, items 1 and 5): a small .gltf
# with an external .bin buffer (written here by /usr/bin/python3, standard library only) bakes
# with settings derived from its size, writes the .vdb and a .nvdb that nanovdb_validate accepts
# (where libnanovdb-tools is installed), carries the up axis, the lights and the scene's file name
# in the .vdb's metadata (where pyopenvdb is importable), and renders. Malformed glTF files,
# settings files and flags exit 1 with a message naming the file and the JSON pointer, and leave
# no output.
#
# Environment: CAUSTIC_BAKE, CAUSTIC_RENDER (binaries).
set -u

: "${CAUSTIC_BAKE:?set CAUSTIC_BAKE to the caustic-bake binary}"
: "${CAUSTIC_RENDER:?set CAUSTIC_RENDER to the caustic-render binary}"
PYTHON=/usr/bin/python3

tmp=$(mktemp -d "${TMPDIR:-/tmp}/caustics-gltf.XXXXXX") || { echo "FAIL: mktemp -d"; exit 1; }
trap 'rm -rf "$tmp"' EXIT
scenes="$tmp/scenes" out="$tmp/out" good="$tmp/good" logs="$tmp/logs"
mkdir -p "$scenes" "$out" "$good" "$logs"

failures=0
cases=0
pass() { cases=$((cases + 1)); echo "PASS $1"; }
skip() { echo "SKIP $1"; }
fail() {
  cases=$((cases + 1)); failures=$((failures + 1))
  echo "FAIL $1: $2"
  if [ -s "$logs/stderr" ]; then sed 's/^/    stderr| /' "$logs/stderr" | head -n 20; fi
}

if [ ! -x "$PYTHON" ]; then
  skip "glTF cases: $PYTHON is not installed"
  exit 0
fi

# scene.gltf + scene.bin: the flat mirror (a 4 m floor, a tilted mirror) in glTF's +Y-up axes,
# a 683 cd (1 W/sr) point light; variants of it for the error cases, each written as NAME.gltf.
"$PYTHON" - "$scenes" <<'EOF'
import copy, json, struct, sys
folder = sys.argv[1]
def quad(c, e1, e2):
    pts = [c, [c[i] + e1[i] for i in range(3)], [c[i] + e1[i] + e2[i] for i in range(3)], [c[i] + e2[i] for i in range(3)]]
    return b"".join(struct.pack("<3f", *p) for p in pts)
floor = quad([-2, 0, 2], [4, 0, 0], [0, 0, -4])
mirror = quad([-0.25, 0.5, -0.125], [0.5, 0, 0], [0, 0.5, 0.25])
indices = struct.pack("<6H", 0, 1, 2, 0, 2, 3)
data = floor + mirror + indices
with open(f"{folder}/scene.bin", "wb") as f:
    f.write(data)
doc = {
    "asset": {"version": "2.0"},
    "extensionsUsed": ["KHR_lights_punctual"],
    "scene": 0,
    "scenes": [{"nodes": [0, 1, 2, 3]}],
    "nodes": [{"mesh": 0}, {"mesh": 1},
              {"translation": [0, 1.25, 1.5], "extensions": {"KHR_lights_punctual": {"light": 0}}},
              {"camera": 0, "translation": [0, 1.5, 4], "rotation": [-0.17364818, 0, 0, 0.98480775]}],
    "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "aspectRatio": 1.333, "znear": 0.1}}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 2, "material": 0}]},
               {"primitives": [{"attributes": {"POSITION": 1}, "indices": 2, "material": 1}]}],
    "materials": [{"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0}},
                  {"name": "mirror", "pbrMetallicRoughness": {"metallicFactor": 1, "roughnessFactor": 0}}],
    "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
                  {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
                  {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}],
    "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 48},
                    {"buffer": 0, "byteOffset": 96, "byteLength": 12}],
    "buffers": [{"uri": "scene.bin", "byteLength": len(data)}],
    "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 683.0, "name": "key"}]}},
}
def write(name, d):
    with open(f"{folder}/{name}.gltf", "w") as f:
        json.dump(d, f)
write("scene", doc)
variants = {}
d = copy.deepcopy(doc); d["meshes"][1]["primitives"][0]["mode"] = 1; variants["lines"] = d
d = copy.deepcopy(doc); d["extensions"]["KHR_lights_punctual"]["lights"][0]["type"] = "spot"; d["extensions"]["KHR_lights_punctual"]["lights"][0]["spot"] = {"innerConeAngle": 0.9, "outerConeAngle": 0.5}; variants["spot"] = d
d = copy.deepcopy(doc); d["buffers"][0]["uri"] = "missing.bin"; variants["missing_buffer"] = d
d = copy.deepcopy(doc); d["extensionsRequired"] = ["KHR_draco_mesh_compression"]; variants["required"] = d
d = copy.deepcopy(doc); d["accessors"][1]["bufferView"] = 9; variants["bad_accessor"] = d
d = copy.deepcopy(doc); d["scenes"][0]["nodes"] = [2, 3]; variants["no_mesh"] = d
for name, d in variants.items():
    write(name, d)
# scene.glb: the same scene as a binary glTF (spec 4.4), the buffer in its BIN chunk.
g = copy.deepcopy(doc); del g["buffers"][0]["uri"]
text = json.dumps(g).encode()
text += b" " * (-len(text) % 4)
bin_chunk = data + b"\0" * (-len(data) % 4)
with open(f"{folder}/scene.glb", "wb") as f:
    f.write(struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(text) + 8 + len(bin_chunk)))
    f.write(struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(bin_chunk), b"BIN\0") + bin_chunk)
with open(f"{folder}/not_json.gltf", "w") as f:
    f.write('{"asset": {"version": "2.0"}, ')
EOF
[ -f "$scenes/scene.gltf" ] || { echo "FAIL: the glTF files were not written"; exit 1; }

# ---------------------------------------------------------------------------------------------
# The valid scene: bake (settings from its size) with a NanoVDB file, then render.
vdb="$good/scene.vdb" nvdb="$good/scene.nvdb"
rc=0
"$CAUSTIC_BAKE" "$scenes/scene.gltf" -o "$vdb" --nanovdb "$nvdb" -q >"$logs/stdout" 2>"$logs/stderr" || rc=$?
if [ "$rc" -ne 0 ]; then
  fail "bake scene.gltf" "exit status $rc"
elif [ ! -s "$vdb" ] || [ ! -s "$nvdb" ]; then
  fail "bake scene.gltf" "the .vdb or the .nvdb is missing or empty"
else
  pass "bake scene.gltf (.vdb and .nvdb)"
fi

if command -v nanovdb_validate >/dev/null 2>&1; then
  rc=0
  nanovdb_validate -v "$nvdb" >"$logs/stdout" 2>"$logs/stderr" || rc=$?
  # nanovdb_validate prints one verdict per grid and exits 0 even for failures in some versions.
  if [ "$rc" -ne 0 ] || grep -qi "fail\|invalid\|error" "$logs/stdout" "$logs/stderr"; then
    cp "$logs/stdout" "$logs/stderr.tmp"; cat "$logs/stderr" >>"$logs/stderr.tmp"; mv "$logs/stderr.tmp" "$logs/stderr"
    fail "nanovdb_validate scene.nvdb" "exit status $rc, or a grid reported invalid"
  elif [ "$(grep -ci "passed" "$logs/stdout")" -lt 3 ]; then
    cp "$logs/stdout" "$logs/stderr"
    fail "nanovdb_validate scene.nvdb" "fewer than 3 grids reported as passed"
  else
    pass "nanovdb_validate scene.nvdb"
  fi
  # Issue 30: every quantization (--nanovdb-codec) and file compression (--nanovdb-compression)
  # validates, and the summary names the .nvdb among the files written.
  for codec in fp16 fpN; do
    for compression in zip blosc; do
      q="$good/scene.$codec.$compression.nvdb"
      rc=0
      "$CAUSTIC_BAKE" "$scenes/scene.gltf" -o "$good/q.vdb" --nanovdb "$q" --nanovdb-codec "$codec" \
        --nanovdb-compression "$compression" >"$logs/stdout" 2>"$logs/stderr" || rc=$?
      if [ "$rc" -ne 0 ] || ! grep -q "^wrote $q\$" "$logs/stderr"; then
        fail "bake --nanovdb-codec $codec --nanovdb-compression $compression" "exit status $rc, or no 'wrote $q' line"
        continue
      fi
      rc=0
      nanovdb_validate -v "$q" >"$logs/stdout" 2>"$logs/stderr" || rc=$?
      if [ "$rc" -ne 0 ] || grep -qi "fail\|invalid\|error" "$logs/stdout" "$logs/stderr" ||
        [ "$(grep -ci "passed" "$logs/stdout")" -lt 3 ]; then
        cat "$logs/stdout" >>"$logs/stderr"
        fail "nanovdb_validate $codec $compression" "exit status $rc, or a grid not reported as passed"
      elif [ "$(stat -c %s "$q")" -ge "$(stat -c %s "$nvdb")" ]; then
        fail "nanovdb $codec $compression" "$(stat -c %s "$q") bytes, not smaller than the uncompressed $(stat -c %s "$nvdb")"
      else
        pass "nanovdb_validate scene.nvdb ($codec, $compression: $(stat -c %s "$q") of $(stat -c %s "$nvdb") bytes)"
      fi
    done
  done
else
  skip "nanovdb_validate: not installed (libnanovdb-tools)"
fi

if "$PYTHON" -c "import pyopenvdb" 2>/dev/null; then
  rc=0
  "$PYTHON" - "$vdb" >"$logs/stdout" 2>"$logs/stderr" <<'EOF' || rc=$?
import sys, pyopenvdb as vdb
meta = vdb.readAllGridMetadata(sys.argv[1])
file_meta = vdb.readMetadata(sys.argv[1])
classes = {g.name: g.gridClass for g in meta}
assert classes["fluence"] == "fog volume", classes
assert classes["fluence_rgb"] == "unknown" and classes["flux"] == "unknown", classes
assert file_meta["caustic_up_axis"] == "z", file_meta
assert (file_meta["caustic_unit_length"], file_meta["caustic_unit_fluence"], file_meta["caustic_unit_flux"],
        file_meta["caustic_unit_light_intensity"]) == ("m", "W/m2", "W/m2", "W/sr"), file_meta
assert file_meta["caustic_source_up_axis"] == "y", file_meta
assert file_meta["caustic_axis_conversion"] == "(x, y, z)_gltf -> (x, -z, y)", file_meta
assert file_meta["caustic_scene_file"] == "scene.gltf", file_meta
assert file_meta["caustic_light_count"] == 1, file_meta
assert file_meta["caustic_light0_type"] == "point", file_meta
pos = file_meta["caustic_light0_position"]
assert max(abs(a - b) for a, b in zip(pos, (0.0, -1.5, 1.25))) < 1e-12, pos
intensity = file_meta["caustic_light0_intensity"]
assert max(abs(a - 1.0) for a in intensity) < 1e-12, intensity
assert abs(file_meta["caustic_voxel_size"] - 4.0 / 256) < 1e-15, file_meta["caustic_voxel_size"]
EOF
  if [ "$rc" -ne 0 ]; then fail "metadata of scene.vdb" "exit status $rc"; else pass "metadata of scene.vdb (classes, up axis, units, light, file name)"; fi
else
  skip "metadata of scene.vdb: pyopenvdb is not importable by $PYTHON"
fi

rc=0
"$CAUSTIC_RENDER" "$scenes/scene.gltf" --caustics "$vdb" -o "$good/scene.exr" --width 32 --height 24 -q \
  >"$logs/stdout" 2>"$logs/stderr" || rc=$?
if [ "$rc" -ne 0 ] || [ ! -s "$good/scene.exr" ]; then fail "render scene.gltf" "exit status $rc"; else pass "render scene.gltf"; fi

# The .glb bakes to the same grids: the file differs only in its metadata (the scene's name).
rc=0
"$CAUSTIC_BAKE" "$scenes/scene.glb" -o "$good/scene_glb.vdb" -q >"$logs/stdout" 2>"$logs/stderr" || rc=$?
if [ "$rc" -ne 0 ] || [ ! -s "$good/scene_glb.vdb" ]; then
  fail "bake scene.glb" "exit status $rc"
elif "$PYTHON" -c "import pyopenvdb" 2>/dev/null; then
  rc=0
  "$PYTHON" - "$vdb" "$good/scene_glb.vdb" >"$logs/stdout" 2>"$logs/stderr" <<'EOF' || rc=$?
import sys, pyopenvdb as vdb
for name in ("fluence", "flux"):
    a, b = vdb.read(sys.argv[1], name), vdb.read(sys.argv[2], name)
    assert a.activeVoxelCount() == b.activeVoxelCount() > 100, (name, a.activeVoxelCount(), b.activeVoxelCount())
    bb = b.getConstAccessor()
    for item in a.citerOnValues():
        assert item.count == 1 and bb.getValue(item.min) == item.value, (name, item.min)
EOF
  if [ "$rc" -ne 0 ]; then fail "bake scene.glb" "its grids differ from scene.gltf's"; else pass "bake scene.glb (same grids as scene.gltf)"; fi
else
  pass "bake scene.glb"
fi

# --voxel-size overrides the derived voxel size; the render still accepts the file (its voxel
# size is not the scene's own, so only the scene hash is compared).
rc=0
"$CAUSTIC_BAKE" "$scenes/scene.gltf" -o "$good/coarse.vdb" --voxel-size 0.05 -q >"$logs/stdout" 2>"$logs/stderr" || rc=$?
rc2=0
"$CAUSTIC_RENDER" "$scenes/scene.gltf" --caustics "$good/coarse.vdb" -o "$good/coarse.exr" --width 16 --height 12 -q \
  >"$logs/stdout" 2>>"$logs/stderr" || rc2=$?
if [ "$rc" -ne 0 ] || [ "$rc2" -ne 0 ]; then fail "bake --voxel-size 0.05 and render" "exit statuses $rc, $rc2"; else pass "bake --voxel-size 0.05 and render"; fi

# A native scene baked with --voxel-size renders without --force: the file records that its
# settings came from the command line (caustic_bake_settings), so only the scene hash is compared.
native="${CAUSTICS_DATA_DIR:-}/scenes/flat_mirror.json"
if [ -f "$native" ]; then
  rc=0
  "$CAUSTIC_BAKE" "$native" -o "$good/native.vdb" --voxel-size 0.05 -q >"$logs/stdout" 2>"$logs/stderr" || rc=$?
  rc2=0
  "$CAUSTIC_RENDER" "$native" --caustics "$good/native.vdb" -o "$good/native.exr" --width 16 --height 12 -q \
    >"$logs/stdout" 2>>"$logs/stderr" || rc2=$?
  if [ "$rc" -ne 0 ] || [ "$rc2" -ne 0 ]; then fail "native scene with --voxel-size renders" "exit statuses $rc, $rc2"; else pass "native scene with --voxel-size renders"; fi
else
  skip "native scene with --voxel-size: CAUSTICS_DATA_DIR is not set"
fi

# --settings is a partial overlay (issue 30, item 2): a file with a few keys bakes, every other
# setting stays the scene's (a glTF scene's derived voxel size: its 4 m floor / 256; a native
# scene's own), and an option beats the file (--tolerance over its 0.05). Read from --stats.
printf '{"light_image_max_level": 1, "tolerance": 0.05}' >"$scenes/partial.json"
stats_of() {  # STATS.json: "voxel_size tolerance"
  "$PYTHON" -c 'import json, sys; s = json.load(open(sys.argv[1])); print(s["voxel_size"], s["tolerance"])' "$1"
}
rc=0
"$CAUSTIC_BAKE" "$scenes/scene.gltf" -o "$good/partial.vdb" --settings "$scenes/partial.json" --tolerance 0.1 \
  --stats "$good/partial.json" -q >"$logs/stdout" 2>"$logs/stderr" || rc=$?
if [ "$rc" -ne 0 ]; then
  fail "glTF scene with a partial settings file" "exit status $rc"
elif [ "$(stats_of "$good/partial.json")" != "0.015625 0.1" ]; then
  fail "glTF scene with a partial settings file" "voxel size and tolerance $(stats_of "$good/partial.json"), expected 0.015625 0.1"
else
  pass "glTF scene with a partial settings file (derived voxel size kept, --tolerance over the file)"
fi
if [ -f "$native" ]; then
  rc=0
  "$CAUSTIC_BAKE" "$native" -o "$good/native_partial.vdb" --settings "$scenes/partial.json" \
    --stats "$good/native_partial.json" -q >"$logs/stdout" 2>"$logs/stderr" || rc=$?
  if [ "$rc" -ne 0 ]; then
    fail "native scene with a partial settings file" "exit status $rc"
  elif [ "$(stats_of "$good/native_partial.json")" != "0.02 0.05" ]; then
    fail "native scene with a partial settings file" "voxel size and tolerance $(stats_of "$good/native_partial.json"), expected 0.02 0.05"
  else
    pass "native scene with a partial settings file (the scene's voxel size kept, the file's tolerance)"
  fi
else
  skip "native scene with a partial settings file: CAUSTICS_DATA_DIR is not set"
fi

# ---------------------------------------------------------------------------------------------
# Bad input: exit 1, the message on stderr, no output.
expect_error() {  # NAME MESSAGE-FRAGMENT ARGS...
  local name=$1 message=$2
  shift 2
  rm -rf "$out"; mkdir -p "$out"
  local rc=0
  "$CAUSTIC_BAKE" "$@" -o "$out/x.vdb" --nanovdb "$out/x.nvdb" -q >"$logs/stdout" 2>"$logs/stderr" || rc=$?
  if [ "$rc" -ne 1 ]; then
    fail "$name" "exit status $rc, expected 1"
  elif ! grep -qF -- "$message" "$logs/stderr"; then
    fail "$name" "stderr lacks: $message"
  elif [ -n "$(ls -A "$out")" ]; then
    fail "$name" "left output behind: $(ls -A "$out" | tr '\n' ' ')"
  else
    pass "$name"
  fi
}

expect_error "line primitive" "lines.gltf: /meshes/1/primitives/0/mode: mode 1 is not a triangle mode" "$scenes/lines.gltf"
expect_error "spot cone" "spot.gltf: /extensions/KHR_lights_punctual/lights/0/spot/innerConeAngle: expected a number in [0, outerConeAngle)" "$scenes/spot.gltf"
expect_error "missing buffer file" "missing_buffer.gltf: /buffers/0/uri: cannot open buffer file" "$scenes/missing_buffer.gltf"
expect_error "unsupported required extension" "required.gltf: /extensionsRequired/0: the file requires the extension \"KHR_draco_mesh_compression\"" "$scenes/required.gltf"
expect_error "bad accessor" "bad_accessor.gltf: /accessors/1/bufferView: expected a buffer view index" "$scenes/bad_accessor.gltf"
expect_error "no mesh" "no_mesh.gltf: /scenes/0: the scene has no triangle mesh" "$scenes/no_mesh.gltf"
expect_error "not JSON" "not_json.gltf: not a valid glTF 2.0 file" "$scenes/not_json.gltf"
expect_error "missing glTF file" "nothing.glb: cannot open glTF file" "$scenes/nothing.glb"
printf '{"voxel_size": 0.05, "light_image_resolution": 8, "max_specular_events": 2, "flux_cutof": 0.1}' >"$scenes/settings.json"
expect_error "settings file with a misspelt key" "settings.json: /flux_cutof: unknown key \"flux_cutof\"" "$scenes/scene.gltf" --settings "$scenes/settings.json"
printf '{"light_image_max_levle": 2}' >"$scenes/partial_typo.json"
expect_error "partial settings file with a misspelt key" "partial_typo.json: /light_image_max_levle: unknown key \"light_image_max_levle\"" "$scenes/scene.gltf" --settings "$scenes/partial_typo.json"
expect_error "voxel size too small" "--voxel-size: expected a number >= 1.5e-05" "$scenes/scene.gltf" --voxel-size 1e-9

echo "$((cases - failures)) of $cases glTF / NanoVDB cases passed"
[ "$failures" -eq 0 ]
