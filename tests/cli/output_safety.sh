#!/usr/bin/env bash
# Output safety (issue 12, items 1-3 and 7): never lose a user's file, never report success on a
# broken one.
#
# * Every output path is checked before any work: a missing or unwritable folder, a folder or a
#   non-regular file at the path, two outputs on one path (also through a symbolic link) and an
#   output on an input all fail at once, and an existing output file survives byte for byte.
# * A full disk (a file-size limit, always; a tiny tmpfs where mount is permitted) makes the run
#   exit non-zero with the path and the system's reason, the existing file byte for byte as it was,
#   no other output renamed into place, and no temporary file left.
# * SIGTERM / SIGINT while the grids are written ends the run with the conventional status
#   (143 / 130), removes the temporary files and leaves the existing file as it was.
#
# Environment: CAUSTIC_BAKE, CAUSTIC_RENDER (binaries).
set -u

: "${CAUSTIC_BAKE:?set CAUSTIC_BAKE to the caustic-bake binary}"
: "${CAUSTIC_RENDER:?set CAUSTIC_RENDER to the caustic-render binary}"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/caustics-output-safety.XXXXXX") || { echo "FAIL: mktemp -d"; exit 1; }
mounted=()
cleanup() {
  local m
  for m in "${mounted[@]}"; do umount "$m" 2>/dev/null; done
  rm -rf "$tmp"
}
trap cleanup EXIT

keep="$tmp/keep"    # pre-existing outputs; they must never change
ref="$tmp/ref"      # byte-for-byte copies of them
logs="$tmp/logs"
mkdir -p "$keep" "$ref" "$logs"

failures=0
cases=0
pass() { cases=$((cases + 1)); echo "PASS $1"; }
fail() {
  cases=$((cases + 1)); failures=$((failures + 1))
  echo "FAIL $1: $2"
  if [ -s "$logs/stderr" ]; then sed 's/^/    stderr| /' "$logs/stderr" | head -n 20; fi
}

# A quick flat-mirror scene (the valid scene of bad_input.sh), and a finer one whose grids take
# longer to write (about 3 MB).
cat >"$tmp/scene.json" <<'EOF'
{
  "version": 1,
  "lights": [{"name": "key", "position": [0.0, -1.5, 1.2], "intensity": 10.0}],
  "materials": [
    {"name": "floor", "type": "diffuse", "albedo": [0.8, 0.8, 0.8]},
    {"name": "mirror", "type": "mirror", "reflectance": [0.95, 0.95, 0.95]}
  ],
  "shapes": [
    {"name": "floor", "type": "quad", "corner": [-2.0, -2.0, 0.0], "edge1": [4.0, 0.0, 0.0], "edge2": [0.0, 4.0, 0.0], "material": "floor"},
    {"name": "mirror", "type": "quad", "corner": [-0.3, 0.15, 0.540192379], "edge1": [0.6, 0.0, 0.0], "edge2": [0.0, -0.3, 0.519615242], "material": "mirror"}
  ],
  "camera": {"eye": [2.6, -2.4, 1.9], "look_at": [0.0, -0.25, 0.35], "fov_y_degrees": 40.0, "width": 64, "height": 48},
  "bake": {
    "bounds": {"min": [-0.85, -0.95, -0.1], "max": [0.85, 0.35, 1.1]},
    "voxel_size": 0.02,
    "light_image_resolution": 64,
    "max_specular_events": 4,
    "receiver_extension_voxels": 2
  }
}
EOF
sed 's/"voxel_size": 0.02/"voxel_size": 0.005/' "$tmp/scene.json" >"$tmp/fine.json"
scene="$tmp/scene.json"
cp -p "$scene" "$tmp/scene.json.orig"  # restored after every case (one case tries to overwrite it)

# The existing outputs: real products of a first run, so that "unchanged" means something.
rc=0
"$CAUSTIC_BAKE" "$scene" -o "$keep/old.vdb" --stats "$keep/old.json" --light-image "$keep/old.png" --quiet \
  >"$logs/stdout" 2>"$logs/stderr" || rc=$?
"$CAUSTIC_RENDER" "$scene" --caustics "$keep/old.vdb" -o "$keep/old.exr" --png "$keep/img.png" --quiet \
  >"$logs/stdout" 2>>"$logs/stderr" || rc=$?
if [ "$rc" -ne 0 ] || [ ! -s "$keep/old.vdb" ] || [ ! -s "$keep/old.exr" ] || [ ! -s "$keep/img.png" ]; then
  fail "setup: first bake and render" "exit $rc"
  exit 1
fi
pass "setup: first bake and render"
cp -p "$keep"/* "$ref/"

# report NAME: PASS when the array `problems` is empty, else FAIL with its entries.
report() {
  if [ ${#problems[@]} -eq 0 ]; then pass "$1"; else local IFS=';'; fail "$1" "${problems[*]}"; fi
}

# The folder must hold exactly the original files, each byte for byte as it was, and no temporary file.
unchanged() {
  local problems=() f name
  for f in "$ref"/*; do
    name=$(basename "$f")
    if [ ! -e "$keep/$name" ]; then problems+=("$name was removed")
    elif ! cmp -s "$f" "$keep/$name"; then problems+=("$name was changed"); fi
  done
  local extra
  extra=$(cd "$keep" && ls -A | grep -v -x -F -f <(cd "$ref" && ls -A) || true)
  if [ -n "$extra" ]; then problems+=("new in the folder: $(echo $extra)"); fi
  local IFS=';'
  echo "${problems[*]}"
}

# Puts $keep back as it was (the originals, nothing else), so that one failure does not spill
# into the next case.
restore() {
  local f
  for f in "$keep"/* "$keep"/.[!.]*; do
    [ -e "$f" ] || [ -L "$f" ] || continue
    [ -e "$ref/$(basename "$f")" ] || rm -f "$f"
  done
  cp -p "$ref"/* "$keep/"
}

# expect_failure NAME STATUS FRAGMENT... -- COMMAND...: COMMAND must exit with STATUS ("nonzero":
# any status 1..127), print every FRAGMENT on stderr, and leave $keep unchanged.
expect_failure() {
  local name=$1 want=$2; shift 2
  local frags=()
  while [ $# -gt 0 ] && [ "$1" != "--" ]; do frags+=("$1"); shift; done
  shift
  local rc=0
  "$@" >"$logs/stdout" 2>"$logs/stderr" </dev/null || rc=$?
  local problems=()
  if [ "$want" = nonzero ]; then
    if [ "$rc" -eq 0 ] || [ "$rc" -ge 128 ]; then problems+=("exit status $rc, expected 1..127"); fi
  elif [ "$rc" -ne "$want" ]; then
    problems+=("exit status $rc, expected $want")
  fi
  local f
  for f in "${frags[@]}"; do grep -q -F -- "$f" "$logs/stderr" || problems+=("stderr lacks '$f'"); done
  local left
  left=$(unchanged)
  if [ -n "$left" ]; then problems+=("$left"); fi
  restore
  cmp -s "$scene" "$tmp/scene.json.orig" || { problems+=("the input scene was overwritten"); cp -p "$tmp/scene.json.orig" "$scene"; }
  if [ ${#problems[@]} -eq 0 ]; then pass "$name (exit $rc)"; else local IFS=';'; fail "$name (exit $rc)" "${problems[*]}"; fi
}

# ---------------------------------------------------------------------------------------------
# 1. Paths checked before any work (items 2 and 3).
k="$keep"
expect_failure "bake: --stats in a missing folder keeps the existing .vdb" 2 \
  "$tmp/nodir/s.json: cannot write: folder '$tmp/nodir' does not exist" \
  -- "$CAUSTIC_BAKE" "$scene" -o "$k/old.vdb" --stats "$tmp/nodir/s.json" --quiet
expect_failure "bake: --light-image in a missing folder keeps the existing .vdb" 2 \
  "$tmp/nodir/p.png: cannot write: folder" \
  -- "$CAUSTIC_BAKE" "$scene" -o "$k/old.vdb" --light-image "$tmp/nodir/p.png" --quiet
mkdir -p "$tmp/adir"
expect_failure "bake: --stats names a folder" 2 \
  "$tmp/adir: cannot write: a folder of that name exists" \
  -- "$CAUSTIC_BAKE" "$scene" -o "$k/old.vdb" --stats "$tmp/adir" --quiet
mkfifo "$tmp/fifo"
expect_failure "bake: --stats names a FIFO" 2 \
  "$tmp/fifo: cannot write: it exists and is not a regular file" \
  -- "$CAUSTIC_BAKE" "$scene" -o "$k/old.vdb" --stats "$tmp/fifo" --quiet
expect_failure "bake: -o X --stats X" 1 \
  "$k/old.vdb: -o and --stats name the same file" \
  -- "$CAUSTIC_BAKE" "$scene" -o "$k/old.vdb" --stats "$k/old.vdb" --quiet
expect_failure "bake: -o X --stats ../keep/X (same file, another spelling)" 1 \
  "-o and --stats name the same file" \
  -- "$CAUSTIC_BAKE" "$scene" -o "$k/old.vdb" --stats "$tmp/adir/../keep/old.vdb" --quiet
ln -s "$k/old.json" "$tmp/link.json"
expect_failure "bake: --stats through a symbolic link onto -o's file" 1 \
  "-o and --stats name the same file" \
  -- "$CAUSTIC_BAKE" "$scene" -o "$k/old.json" --stats "$tmp/link.json" --quiet
expect_failure "bake: --light-image X -o X" 1 \
  "-o and --light-image name the same file" \
  -- "$CAUSTIC_BAKE" "$scene" -o "$k/old.png" --light-image "$k/old.png" --quiet
expect_failure "bake: -o onto the input scene" 1 \
  "$scene: -o would overwrite the input file" \
  -- "$CAUSTIC_BAKE" "$scene" -o "$scene" --quiet
expect_failure "bake: --light-image that is not a .png" 1 \
  "--light-image: the picture must be a .png file" \
  -- "$CAUSTIC_BAKE" "$scene" -o "$k/old.vdb" --light-image "$k/old.jpg" --quiet
expect_failure "render: --png in a missing folder keeps the existing .exr" 2 \
  "$tmp/nodir/p.png: cannot write: folder '$tmp/nodir' does not exist" \
  -- "$CAUSTIC_RENDER" "$scene" --caustics "$k/old.vdb" -o "$k/old.exr" --png "$tmp/nodir/p.png" --quiet
ln -s "$k/old.exr" "$tmp/link.png"
expect_failure "render: --png through a symbolic link onto -o's file" 1 \
  "-o and --png name the same file" \
  -- "$CAUSTIC_RENDER" "$scene" --caustics "$k/old.vdb" -o "$k/old.exr" --png "$tmp/link.png" --quiet
expect_failure "render: a bad caustics file keeps both existing images" 1 \
  "$k/old.json: cannot open caustics file" \
  -- "$CAUSTIC_RENDER" "$scene" --caustics "$k/old.json" -o "$k/old.exr" --png "$k/img.png" --quiet

# A symbolic link as the output is kept: its target is replaced.
rc=0
"$CAUSTIC_BAKE" "$scene" -o "$tmp/link.json" --quiet >"$logs/stdout" 2>"$logs/stderr" || rc=$?
if [ "$rc" -eq 0 ] && [ -L "$tmp/link.json" ] && [ -s "$k/old.json" ] && ! cmp -s "$k/old.json" "$ref/old.json"; then
  pass "bake: -o through a symbolic link replaces its target and keeps the link"
else
  fail "bake: -o through a symbolic link replaces its target and keeps the link" "exit $rc"
fi
rm -f "$tmp/link.json" "$tmp/link.png"
restore

# ---------------------------------------------------------------------------------------------
# 2. A full disk (item 1). A file-size limit (ulimit -f, in KiB) makes every write past it fail
#    with EFBIG, as a full disk does; it needs no privileges.
expect_failure "bake: file-size limit while writing the grids" 2 \
  "$k/old.vdb: cannot write caustics grids: File too large" \
  -- bash -c 'ulimit -f 64 && exec "$@"' bake "$CAUSTIC_BAKE" "$scene" -o "$k/old.vdb" --stats "$k/old.json" --quiet
expect_failure "render: file-size limit while writing the EXR" 2 \
  "$k/old.exr: cannot write image" \
  -- bash -c 'ulimit -f 1 && exec "$@"' render "$CAUSTIC_RENDER" "$scene" --caustics "$k/old.vdb" -o "$k/old.exr" --png "$k/img.png" --quiet

# A tiny tmpfs, where this user may mount one (root, outside restricted containers).
full="$tmp/full"
mkdir -p "$full"
if mount -t tmpfs -o size=256k tmpfs "$full" 2>/dev/null; then
  mounted+=("$full")
  # Full: an existing small file there, and no room for the grids.
  echo "an old caustics file" >"$full/old.vdb"
  cp -p "$full/old.vdb" "$tmp/old.vdb.ref"
  rc=0
  "$CAUSTIC_BAKE" "$scene" -o "$full/old.vdb" --stats "$k/new.json" --quiet >"$logs/stdout" 2>"$logs/stderr" || rc=$?
  problems=()
  [ "$rc" -ne 0 ] && [ "$rc" -lt 128 ] || problems+=("exit status $rc")
  grep -q -F "$full/old.vdb: cannot write caustics grids: No space left on device" "$logs/stderr" || problems+=("no ENOSPC message")
  cmp -s "$full/old.vdb" "$tmp/old.vdb.ref" || problems+=("the existing .vdb changed")
  [ "$(ls -A "$full")" = "old.vdb" ] || problems+=("left in the tmpfs: $(ls -A "$full" | tr '\n' ' ')")
  [ ! -e "$k/new.json" ] || problems+=("the stats were renamed into place without the grids")
  report "bake: full tmpfs (grids)"
  restore

  # Nearly full: the grids fit elsewhere, the statistics, the light image or the PNG do not.
  head -c $((256 * 1024)) /dev/zero >"$full/filler" 2>/dev/null
  for what in stats light-image png; do
    case $what in
      stats) cmd=("$CAUSTIC_BAKE" "$scene" -o "$k/new.vdb" --stats "$full/s.json" --quiet); frag="$full/s.json: cannot write statistics"; new="$k/new.vdb" ;;
      light-image) cmd=("$CAUSTIC_BAKE" "$scene" -o "$k/new.vdb" --light-image "$full/p.png" --quiet); frag="$full/p.png: cannot write light-image picture"; new="$k/new.vdb" ;;
      png) cmd=("$CAUSTIC_RENDER" "$scene" --caustics "$k/old.vdb" -o "$k/new.exr" --png "$full/p.png" --quiet); frag="$full/p.png: cannot write image"; new="$k/new.exr" ;;
    esac
    rc=0
    "${cmd[@]}" >"$logs/stdout" 2>"$logs/stderr" || rc=$?
    problems=()
    [ "$rc" -ne 0 ] && [ "$rc" -lt 128 ] || problems+=("exit status $rc")
    grep -q -F "$frag" "$logs/stderr" || problems+=("stderr lacks '$frag'")
    grep -q -e "No space left on device" -e "may be full" "$logs/stderr" || problems+=("the reason (full disk) is not given")
    [ "$(ls -A "$full" | tr '\n' ' ')" = "filler old.vdb " ] || problems+=("left in the tmpfs: $(ls -A "$full" | tr '\n' ' ')")
    [ ! -e "$new" ] || problems+=("$(basename "$new") was renamed into place without the side output")
    left=$(unchanged)
    [ -z "$left" ] || problems+=("$left")
    report "full tmpfs: $what"
    rm -f "$new"
    restore
  done

  # Read-only: refused before any work, with the reason.
  if mount -o remount,ro "$full" 2>/dev/null; then
    expect_failure "bake: read-only folder" 2 \
      "$full/x.vdb: cannot write: folder '$full' is not writable: Read-only file system" \
      -- "$CAUSTIC_BAKE" "$scene" -o "$full/x.vdb" --quiet
  else
    echo "SKIP read-only folder: cannot remount the tmpfs read-only"
  fi
else
  echo "SKIP full tmpfs cases: mount -t tmpfs is not permitted here (the file-size limit cases above ran)"
fi

# ---------------------------------------------------------------------------------------------
# 3. A signal while the grids are written (item 7): the temporary file is removed, the existing
#    file kept, and the status is 128 + the signal.
signal_during_write() {
  local sig=$1 want=$2 attempt rc seen
  local launch=()
  if [ "$sig" = INT ]; then launch=(env --default-signal=INT); fi
  for attempt in 1 2 3 4 5; do
    rm -f "$keep"/.*.tmp-* 2>/dev/null
    # A background job of a non-interactive shell ignores SIGINT: env restores the default.
    "${launch[@]}" "$CAUSTIC_BAKE" "$tmp/fine.json" -o "$keep/old.vdb" --stats "$keep/old.json" --quiet \
      >"$logs/stdout" 2>"$logs/stderr" </dev/null &
    local pid=$!
    seen=0
    while kill -0 "$pid" 2>/dev/null; do
      if compgen -G "$keep/.old.tmp-*.vdb" >/dev/null; then kill -s "$sig" "$pid"; seen=1; break; fi
    done
    rc=0
    wait "$pid" || rc=$?
    if [ "$seen" -eq 1 ]; then break; fi
  done
  problems=()
  [ "$seen" -eq 1 ] || problems+=("the temporary .vdb was never seen in 5 runs")
  [ "$rc" -eq "$want" ] || problems+=("exit status $rc, expected $want")
  local left
  left=$(unchanged)
  [ -z "$left" ] || problems+=("$left")
  report "bake: SIG$sig while writing the grids"
  restore
}
signal_during_write TERM 143
if env --default-signal=INT true 2>/dev/null; then
  signal_during_write INT 130
else
  echo "SKIP SIGINT case: this env has no --default-signal (coreutils < 8.31)"
fi

echo "output_safety: $((cases - failures)) of $cases cases passed"
if [ "$failures" -ne 0 ]; then
  echo "output_safety: $failures failure(s)"
  exit 1
fi
echo "output_safety: all cases passed"
exit 0
