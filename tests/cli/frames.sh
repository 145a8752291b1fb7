#!/usr/bin/env bash
# Frame sequences from the command line (issue 29 item 1; bake/frame_sequence.h): the animated
# glTF data/scenes/glass_sphere_moving.gltf baked over frames 1-3 writes one .vdb, statistics file
# and lightmap per frame with #### replaced by the zero-padded frame number, and shows the frames
# in its progress; frame 2 baked alone (--frames 2-2) is the same file byte for byte. Outputs
# without ####, --fps without --frames and a native scene that is no numbered sequence exit 1
# with nothing written. A native sequence whose second scene file is broken exits 1 after frame 1
# is written, and leaves frame 2's existing file as it was, with no temporary file behind.
#
# Environment: CAUSTIC_BAKE (binary), CAUSTICS_DATA_DIR (data/).
set -u

: "${CAUSTIC_BAKE:?set CAUSTIC_BAKE to the caustic-bake binary}"
: "${CAUSTICS_DATA_DIR:?set CAUSTICS_DATA_DIR to the data folder}"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/caustics-frames.XXXXXX") || { echo "FAIL: mktemp -d"; exit 1; }
trap 'rm -rf "$tmp"' EXIT
out="$tmp/out" logs="$tmp/logs"
mkdir -p "$out" "$logs"
scene="$CAUSTICS_DATA_DIR/scenes/glass_sphere_moving.gltf"
settings="$tmp/settings.json"
printf '{"voxel_size": 0.04, "light_image_resolution": 16, "max_specular_events": 8}' >"$settings"

failures=0
cases=0
pass() { cases=$((cases + 1)); echo "PASS $1"; }
fail() {
  cases=$((cases + 1)); failures=$((failures + 1))
  echo "FAIL $1: $2"
  if [ -s "$logs/stderr" ]; then sed 's/^/    stderr| /' "$logs/stderr" | head -n 20; fi
}

# ---------------------------------------------------------------------------------------------
rc=0
"$CAUSTIC_BAKE" "$scene" --settings "$settings" --frames 1-3 -o "$out/c.####.vdb" --stats "$out/c.####.json" \
  --lightmap Floor --lightmap-resolution 32 >"$logs/stdout" 2>"$logs/stderr" || rc=$?
missing=""
for f in 0001 0002 0003; do
  for file in "c.$f.vdb" "c.$f.json" "c.lightmap.Floor.$f.exr"; do
    [ -s "$out/$file" ] || missing="$missing $file"
  done
done
if [ "$rc" -ne 0 ]; then
  fail "frames 1-3" "exit status $rc"
elif [ -n "$missing" ]; then
  fail "frames 1-3" "missing:$missing"
elif ! grep -qF "frame 2/3 (2), t = 0.0833333 s" "$logs/stderr"; then
  fail "frames 1-3" "stderr does not show frame 2/3 (2) at t = 0.0833333 s"
else
  pass "frames 1-3 write one file per output and frame"
fi

rc=0
"$CAUSTIC_BAKE" "$scene" --settings "$settings" --frames 2-2 -o "$out/alone.####.vdb" -q >"$logs/stdout" 2>"$logs/stderr" || rc=$?
if [ "$rc" -ne 0 ]; then
  fail "frame 2 alone" "exit status $rc"
elif ! cmp -s "$out/c.0002.vdb" "$out/alone.0002.vdb"; then
  fail "frame 2 alone" "differs from frame 2 of the sequence"
elif cmp -s "$out/c.0001.vdb" "$out/c.0003.vdb"; then
  fail "frame 2 alone" "frames 1 and 3 are the same file: the sphere did not move"
else
  pass "frame 2 alone is byte-identical to frame 2 of the sequence"
fi

# ---------------------------------------------------------------------------------------------
# Refusals: exit 1, the message, nothing written.
expect_error() {  # NAME MESSAGE-FRAGMENT ARGS...
  local name=$1 message=$2
  shift 2
  local dir="$tmp/refused"
  rm -rf "$dir"; mkdir -p "$dir"
  local rc=0
  (cd "$dir" && "$CAUSTIC_BAKE" "$@" -q) >"$logs/stdout" 2>"$logs/stderr" || rc=$?
  if [ "$rc" -ne 1 ]; then
    fail "$name" "exit status $rc, expected 1"
  elif ! grep -qF -- "$message" "$logs/stderr"; then
    fail "$name" "stderr lacks: $message"
  elif [ -n "$(ls -A "$dir")" ]; then
    fail "$name" "left output behind: $(ls -A "$dir" | tr '\n' ' ')"
  else
    pass "$name"
  fi
}
expect_error "-o without ####" "-o 'x.vdb': with --frames every output path needs the frame token ####" \
  "$scene" --frames 1-2 -o x.vdb
expect_error "--stats without ####" "--stats 's.json': with --frames every output path needs the frame token ####" \
  "$scene" --frames 1-2 -o 'x.####.vdb' --stats s.json
expect_error "--fps without --frames" "--fps requires --frames" "$scene" --fps 30 -o x.vdb
expect_error "bad range" "--frames '5-1': expected A-B or A-B:STEP" "$scene" --frames 5-1 -o 'x.####.vdb'
expect_error "native scene without ####" "is a native scene, which has no animation" \
  "$CAUSTICS_DATA_DIR/scenes/flat_mirror.json" --frames 1-2 -o 'x.####.vdb'

# ---------------------------------------------------------------------------------------------
# A failure at frame 2 of a native sequence: frame 1 written, frame 2's old file untouched.
seq="$tmp/seq"
mkdir -p "$seq"
cp "$CAUSTICS_DATA_DIR/scenes/flat_mirror.json" "$seq/s.0001.json"
printf '{"version": 1, "lights": [' >"$seq/s.0002.json"
printf 'old' >"$seq/o.0002.vdb"
rc=0
"$CAUSTIC_BAKE" "$seq/s.####.json" --settings "$settings" --frames 1-2 -o "$seq/o.####.vdb" -q \
  >"$logs/stdout" 2>"$logs/stderr" || rc=$?
if [ "$rc" -ne 1 ]; then
  fail "failure at frame 2" "exit status $rc, expected 1"
elif ! grep -qF "s.0002.json:1:27: malformed JSON" "$logs/stderr" || ! grep -qF "frame 2/2 (2) failed" "$logs/stderr"; then
  fail "failure at frame 2" "stderr does not name the frame and the file"
elif [ ! -s "$seq/o.0001.vdb" ]; then
  fail "failure at frame 2" "frame 1 was not written"
elif [ "$(cat "$seq/o.0002.vdb")" != "old" ]; then
  fail "failure at frame 2" "frame 2's existing file was changed"
elif ls -A "$seq" | grep -q '^\.'; then
  fail "failure at frame 2" "left a temporary file: $(ls -A "$seq" | grep '^\.' | tr '\n' ' ')"
else
  pass "a failure at frame 2 keeps frame 1 and leaves frame 2's file as it was"
fi

echo "$((cases - failures)) of $cases frame cases passed"
[ "$failures" -eq 0 ]
