#!/usr/bin/env bash
# Hostile input against the newer features, from the command line (issue 31):
#
# * item 1: no output may overwrite any file the scene reads: an OBJ mesh (--stats m.obj), a
#   medium's density grid (-o dens.vdb), a glTF buffer (--nanovdb scene.bin), a glTF image
#   (caustic-render --png tex.png); each exits 1 naming the output and the input, and the input
#   stays byte for byte;
# * item 7: FIFOs: a glTF buffer uri exits 1 at once naming the file and /buffers/0/uri, an image
#   uri is never opened (the bake runs), caustic-render --caustics FIFO exits 1; a folder as a
#   buffer uri names the file and the place;
# * items 3 and 4 end to end: a wrapped-around accessor offset and 10^5 nested arrays exit 1 (not
#   a signal);
# * smaller: --threads -1 states the range plainly; a dangling symbolic link at --nanovdb is kept
#   and its target written.
# Every command runs under `timeout 60`: a hang fails the case (status 124) instead of the suite.
#
# Environment: CAUSTIC_BAKE, CAUSTIC_RENDER (binaries), CAUSTICS_DATA_DIR.
set -u

: "${CAUSTIC_BAKE:?set CAUSTIC_BAKE to the caustic-bake binary}"
: "${CAUSTIC_RENDER:?set CAUSTIC_RENDER to the caustic-render binary}"
: "${CAUSTICS_DATA_DIR:?set CAUSTICS_DATA_DIR to the data folder}"
PYTHON=/usr/bin/python3

tmp=$(mktemp -d "${TMPDIR:-/tmp}/caustics-hostile.XXXXXX") || { echo "FAIL: mktemp -d"; exit 1; }
trap 'rm -rf "$tmp"' EXIT
logs="$tmp/logs"
mkdir -p "$logs"

failures=0
cases=0
pass() { cases=$((cases + 1)); echo "PASS $1"; }
fail() {
  cases=$((cases + 1)); failures=$((failures + 1))
  echo "FAIL $1: $2"
  if [ -s "$logs/stderr" ]; then sed 's/^/    stderr| /' "$logs/stderr" | head -n 20; fi
}

# run_case NAME STATUS FRAGMENT... -- COMMAND...: COMMAND (under timeout 60) must exit with STATUS
# and print every FRAGMENT on stderr.
run_case() {
  local name=$1 want=$2; shift 2
  local frags=()
  while [ $# -gt 0 ] && [ "$1" != "--" ]; do frags+=("$1"); shift; done
  shift
  local rc=0
  timeout 60 "$@" >"$logs/stdout" 2>"$logs/stderr" </dev/null || rc=$?
  local problems=()
  [ "$rc" -eq "$want" ] || problems+=("exit status $rc, expected $want")
  local f
  for f in "${frags[@]}"; do grep -q -F -- "$f" "$logs/stderr" || problems+=("stderr lacks '$f'"); done
  if [ ${#problems[@]} -eq 0 ]; then pass "$name (exit $rc)"; else local IFS=';'; fail "$name" "${problems[*]}"; fi
}

# same_bytes NAME FILE COPY: the input FILE is still byte for byte COPY.
same_bytes() {
  if cmp -s "$2" "$3"; then pass "$1"; else fail "$1" "$2 was changed"; fi
}

s="$tmp/s"
mkdir -p "$s"
# The flat mirror of bad_input.sh, with the mirror as an OBJ mesh.
cat >"$s/m.obj" <<'OBJ'
v -0.3 0.15 0.540192379
v 0.3 0.15 0.540192379
v 0.3 -0.15 1.059807621
v -0.3 -0.15 1.059807621
f 1 2 3
f 1 3 4
OBJ
cat >"$s/mesh.json" <<'JSON'
{
  "version": 1,
  "lights": [{"name": "key", "position": [0.0, -1.5, 1.2], "intensity": 10.0}],
  "materials": [
    {"name": "floor", "type": "diffuse", "albedo": [0.8, 0.8, 0.8]},
    {"name": "mirror", "type": "mirror", "reflectance": [0.95, 0.95, 0.95]}
  ],
  "shapes": [
    {"name": "floor", "type": "quad", "corner": [-2.0, -2.0, 0.0], "edge1": [4.0, 0.0, 0.0], "edge2": [0.0, 4.0, 0.0], "material": "floor"},
    {"name": "mirror", "type": "mesh", "file": "m.obj", "material": "mirror"}
  ],
  "camera": {"eye": [2.6, -2.4, 1.9], "look_at": [0.0, -0.25, 0.35], "fov_y_degrees": 40.0, "width": 32, "height": 24},
  "bake": {"bounds": {"min": [-0.85, -0.95, -0.1], "max": [0.85, 0.35, 1.1]}, "voxel_size": 0.04,
           "light_image_resolution": 16, "max_specular_events": 4}
}
JSON
cp "$CAUSTICS_DATA_DIR/media/smoke.vdb" "$s/dens.vdb"
sed -e 's/"version": 1/"version": 2/' \
    -e 's|"materials": \[|"media": [{"name": "smoke", "sigma_s": 0.1, "density": {"file": "dens.vdb"}}], "medium": "smoke", "materials": [|' \
    "$s/mesh.json" >"$s/fog.json"
cp -p "$s/m.obj" "$tmp/m.obj.orig"
cp -p "$s/dens.vdb" "$tmp/dens.vdb.orig"
bake_args=(--quiet)

run_case "bake: --stats onto the scene's OBJ mesh" 1 "$s/m.obj: --stats would overwrite the input file" \
  -- "$CAUSTIC_BAKE" "$s/mesh.json" -o "$s/out.vdb" --stats "$s/m.obj" "${bake_args[@]}"
same_bytes "bake: the OBJ mesh is left as it was" "$s/m.obj" "$tmp/m.obj.orig"
run_case "bake: -o onto the medium's density grid (through ..)" 1 "-o would overwrite the input file" \
  -- "$CAUSTIC_BAKE" "$s/fog.json" -o "$s/../s/dens.vdb" "${bake_args[@]}"
same_bytes "bake: the density grid is left as it was" "$s/dens.vdb" "$tmp/dens.vdb.orig"
ln -s m.obj "$s/link.json"
run_case "bake: --stats through a symbolic link onto the OBJ mesh" 1 "--stats would overwrite the input file" \
  -- "$CAUSTIC_BAKE" "$s/mesh.json" -o "$s/out.vdb" --stats "$s/link.json" "${bake_args[@]}"
same_bytes "bake: the OBJ mesh is left as it was (link)" "$s/m.obj" "$tmp/m.obj.orig"
rm -f "$s/link.json" "$s/out.vdb" "$s/i.exr"

# Threads: the range plainly, not the largest double in 309 digits.
run_case "bake: --threads -1 says the range" 1 "--threads" "not in range 0 to 4096" \
  -- "$CAUSTIC_BAKE" "$s/mesh.json" -o "$s/out.vdb" --threads -1 "${bake_args[@]}"
if [ "$(wc -c <"$logs/stderr")" -lt 300 ]; then pass "bake: --threads -1 message is short"; else fail "bake: --threads -1 message is short" "$(wc -c <"$logs/stderr") bytes"; fi

# Dangling symbolic link at --nanovdb: kept, its target written.
ln -s "nano/grids.nvdb" "$s/link.nvdb"
mkdir -p "$s/nano"
run_case "bake: --nanovdb onto a dangling symbolic link" 0 \
  -- "$CAUSTIC_BAKE" "$s/mesh.json" -o "$s/out.vdb" --nanovdb "$s/link.nvdb" "${bake_args[@]}"
if [ -L "$s/link.nvdb" ] && [ -s "$s/nano/grids.nvdb" ]; then pass "bake: the link is kept and its target written"
else fail "bake: the link is kept and its target written" "link: $(ls -l "$s/link.nvdb" 2>&1)"; fi

if [ ! -x "$PYTHON" ]; then
  echo "SKIP glTF cases: $PYTHON is not installed"
else
  g="$tmp/g"
  mkdir -p "$g"
  "$PYTHON" - "$g" <<'PY'
import copy, json, struct, sys
folder = sys.argv[1]
def quad(c, e1, e2):
    pts = [c, [c[i] + e1[i] for i in range(3)], [c[i] + e1[i] + e2[i] for i in range(3)], [c[i] + e2[i] for i in range(3)]]
    return b"".join(struct.pack("<3f", *p) for p in pts)
data = quad([-2, 0, 2], [4, 0, 0], [0, 0, -4]) + quad([-0.25, 0.5, -0.125], [0.5, 0, 0], [0, 0.5, 0.25]) + struct.pack("<6H", 0, 1, 2, 0, 2, 3)
open(f"{folder}/scene.bin", "wb").write(data)
doc = {
    "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1, 2]}],
    "nodes": [{"mesh": 0}, {"mesh": 1}, {"translation": [0, 1.25, 1.5], "extensions": {"KHR_lights_punctual": {"light": 0}}}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 2, "material": 0}]},
               {"primitives": [{"attributes": {"POSITION": 1}, "indices": 2, "material": 1}]}],
    "materials": [{"pbrMetallicRoughness": {"metallicFactor": 0}}, {"pbrMetallicRoughness": {"metallicFactor": 1, "roughnessFactor": 0}}],
    "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
                  {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
                  {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}],
    "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 48},
                    {"buffer": 0, "byteOffset": 96, "byteLength": 12}],
    "buffers": [{"uri": "scene.bin", "byteLength": len(data)}],
    "images": [{"uri": "tex.png"}],
    "extensionsUsed": ["KHR_lights_punctual"],
    "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 683.0}]}},
}
def write(name, d, text=None):
    with open(f"{folder}/{name}.gltf", "w") as f:
        f.write(text if text is not None else json.dumps(d))
write("scene", doc)
d = copy.deepcopy(doc); d["buffers"][0]["uri"] = "fifo.bin"; write("fifo_buffer", d)
d = copy.deepcopy(doc); d["buffers"][0]["uri"] = "folder.bin"; write("folder_buffer", d)
d = copy.deepcopy(doc); d["images"][0]["uri"] = "fifo.png"; write("fifo_image", d)
d = copy.deepcopy(doc); d["accessors"][0]["byteOffset"] = 2**64 - 12000; d["accessors"][0]["count"] = 1000; write("wrap", d)
text = json.dumps(doc).replace('"asset": {"version": "2.0"}', '"asset": {"version": "2.0", "extras": ' + "[" * 100000 + "]" * 100000 + "}")
write("deep", None, text)
PY
  printf 'not really a png' >"$g/tex.png"
  cp -p "$g/scene.bin" "$tmp/scene.bin.orig"
  cp -p "$g/tex.png" "$tmp/tex.png.orig"
  run_case "bake: --nanovdb onto the glTF buffer" 1 "$g/scene.bin: --nanovdb would overwrite the input file" \
    -- "$CAUSTIC_BAKE" "$g/scene.gltf" -o "$g/out.vdb" --nanovdb "$g/scene.bin" "${bake_args[@]}"
  same_bytes "bake: the glTF buffer is left as it was" "$g/scene.bin" "$tmp/scene.bin.orig"
  run_case "render: --png onto the glTF image" 1 "$g/tex.png: --png would overwrite the input file" \
    -- "$CAUSTIC_RENDER" "$g/scene.gltf" --no-caustics -o "$g/i.exr" --png "$g/tex.png" --quiet
  same_bytes "render: the glTF image is left as it was" "$g/tex.png" "$tmp/tex.png.orig"

  mkfifo "$g/fifo.bin" "$g/fifo.png" "$g/fifo.vdb"
  mkdir -p "$g/folder.bin"
  run_case "bake: a FIFO as a glTF buffer" 1 "$g/fifo_buffer.gltf: /buffers/0/uri: buffer file '$g/fifo.bin' is not a regular file" \
    -- "$CAUSTIC_BAKE" "$g/fifo_buffer.gltf" -o "$g/out.vdb" "${bake_args[@]}"
  run_case "bake: a folder as a glTF buffer" 1 "$g/folder_buffer.gltf: /buffers/0/uri: buffer file '$g/folder.bin' is a folder" \
    -- "$CAUSTIC_BAKE" "$g/folder_buffer.gltf" -o "$g/out.vdb" "${bake_args[@]}"
  run_case "bake: a FIFO as a glTF image is never opened" 0 \
    -- "$CAUSTIC_BAKE" "$g/fifo_image.gltf" -o "$g/out.vdb" "${bake_args[@]}"
  run_case "render: a FIFO as --caustics" 1 "$g/fifo.vdb: cannot open caustics file: is not a regular file" \
    -- "$CAUSTIC_RENDER" "$g/scene.gltf" --caustics "$g/fifo.vdb" -o "$g/i.exr" --quiet
  run_case "bake: an accessor offset that wraps around" 1 "$g/wrap.gltf: /accessors/0/byteOffset:" \
    -- "$CAUSTIC_BAKE" "$g/wrap.gltf" -o "$g/out.vdb" "${bake_args[@]}"
  run_case "bake: 10^5 nested arrays in asset.extras" 1 "$g/deep.gltf: /asset/extras/0/0/" "nested deeper than 64 levels" \
    -- "$CAUSTIC_BAKE" "$g/deep.gltf" -o "$g/out.vdb" "${bake_args[@]}"
fi

echo "hostile_input: $((cases - failures)) of $cases cases passed"
if [ "$failures" -ne 0 ]; then
  echo "hostile_input: $failures failure(s)"
  exit 1
fi
echo "hostile_input: all cases passed"
exit 0
