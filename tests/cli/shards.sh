#!/usr/bin/env bash
# Shards from the command line (issue 29 item 4; bake/shard.h, merge/main.cpp): glass_sphere baked
# as 3 shards (--shard K/3) and merged by caustic-merge, given in another order, is the whole
# bake's file byte for byte, and each shard's summary names its tiles. caustic-merge with a shard
# missing, with a shard twice, or with a whole bake's file exits 1, names the problem and leaves
# an existing output as it was; --shard with a bad K/N or with --lightmap exits 1 writing nothing.
# A shard plan (--write-shard-plan, then --shard K/N --shard-plan): the shards merge to the whole
# bake byte for byte; a plan of another scene is refused (exit 1, naming the plan, nothing written).
#
# Environment: CAUSTIC_BAKE, CAUSTIC_MERGE (binaries), CAUSTICS_DATA_DIR (data/).
set -u

: "${CAUSTIC_BAKE:?set CAUSTIC_BAKE to the caustic-bake binary}"
: "${CAUSTIC_MERGE:?set CAUSTIC_MERGE to the caustic-merge binary}"
: "${CAUSTICS_DATA_DIR:?set CAUSTICS_DATA_DIR to the data folder}"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/caustics-shards.XXXXXX") || { echo "FAIL: mktemp -d"; exit 1; }
trap 'rm -rf "$tmp"' EXIT
scene="$CAUSTICS_DATA_DIR/scenes/glass_sphere.json"
settings="$tmp/settings.json"
printf '{"voxel_size": 0.04, "light_image_resolution": 16, "light_image_max_level": 2}' >"$settings"

failures=0
cases=0
pass() { cases=$((cases + 1)); echo "PASS $1"; }
fail() {
  cases=$((cases + 1)); failures=$((failures + 1))
  echo "FAIL $1: $2"
  if [ -s "$tmp/stderr" ]; then sed 's/^/    stderr| /' "$tmp/stderr" | head -n 20; fi
}

"$CAUSTIC_BAKE" "$scene" --settings "$settings" -o "$tmp/whole.vdb" -q || fail "whole bake" "exit $?"
ok=1
for k in 1 2 3; do
  if ! "$CAUSTIC_BAKE" "$scene" --settings "$settings" --shard "$k/3" -o "$tmp/s$k.vdb" 2>"$tmp/stderr"; then ok=0; fi
  grep -q "shard $k of 3: light-image tiles" "$tmp/stderr" || ok=0
done
[ $ok = 1 ] && pass "three shards baked, each naming its tiles" || fail "three shards" "a shard failed or named no tiles"

rc=0
"$CAUSTIC_MERGE" "$tmp/s3.vdb" "$tmp/s1.vdb" "$tmp/s2.vdb" -o "$tmp/merged.vdb" 2>"$tmp/stderr" || rc=$?
if [ $rc -eq 0 ] && cmp -s "$tmp/whole.vdb" "$tmp/merged.vdb" && grep -q "3 shards" "$tmp/stderr"; then
  pass "the merge is the whole bake byte for byte"
else
  fail "merge" "exit $rc, or the merged file differs from the whole bake"
fi

echo "an old file" >"$tmp/out.vdb"
refuse() {  # NAME EXPECTED-MESSAGE ARGS...
  local name="$1" message="$2"
  shift 2
  local rc=0
  "$CAUSTIC_MERGE" "$@" -o "$tmp/out.vdb" 2>"$tmp/stderr" || rc=$?
  if [ $rc -eq 1 ] && grep -q -- "$message" "$tmp/stderr" && [ "$(cat "$tmp/out.vdb")" = "an old file" ]; then
    pass "$name"
  else
    fail "$name" "exit $rc (expected 1 with '$message' and the old output kept)"
  fi
}
refuse "a missing shard" "1 of the 3 shards is missing (shard 2" "$tmp/s1.vdb" "$tmp/s3.vdb"
refuse "a repeated shard" "shard 1 of 3 is given twice" "$tmp/s1.vdb" "$tmp/s1.vdb" "$tmp/s2.vdb" "$tmp/s3.vdb"
refuse "a whole bake's file" "not a shard file" "$tmp/s1.vdb" "$tmp/s2.vdb" "$tmp/whole.vdb"
left=$(find "$tmp" -name '.*' | wc -l)
[ "$left" -eq 0 ] && pass "no temporary file left" || fail "temporary files" "$left left behind"

for args in "--shard 0/3" "--shard 4/3" "--shard 1/3 --lightmap floor"; do
  rc=0
  # shellcheck disable=SC2086
  "$CAUSTIC_BAKE" "$scene" --settings "$settings" $args -o "$tmp/bad.vdb" 2>"$tmp/stderr" || rc=$?
  if [ $rc -eq 1 ] && [ ! -e "$tmp/bad.vdb" ] && grep -q -- "--shard" "$tmp/stderr"; then
    pass "refused: $args"
  else
    fail "refused: $args" "exit $rc (expected 1 and nothing written)"
  fi
done

rc=0
"$CAUSTIC_BAKE" "$scene" --settings "$settings" --write-shard-plan "$tmp/sphere.shardplan" 2>"$tmp/stderr" || rc=$?
if [ $rc -eq 0 ] && [ -s "$tmp/sphere.shardplan" ] && grep -q "shard plan: pass 1 of 1 light image" "$tmp/stderr" &&
  grep -q "wrote $tmp/sphere.shardplan" "$tmp/stderr"; then
  pass "the shard plan is written and named"
else
  fail "shard plan" "exit $rc, or no plan, or no summary"
fi
ok=1
for k in 1 2 3; do
  "$CAUSTIC_BAKE" "$scene" --settings "$settings" --shard "$k/3" --shard-plan "$tmp/sphere.shardplan" -o "$tmp/p$k.vdb" -q \
    2>"$tmp/stderr" || ok=0
done
if [ $ok = 1 ] && "$CAUSTIC_MERGE" "$tmp/p2.vdb" "$tmp/p3.vdb" "$tmp/p1.vdb" -o "$tmp/planned.vdb" 2>"$tmp/stderr" &&
  cmp -s "$tmp/whole.vdb" "$tmp/planned.vdb"; then
  pass "three shards from the plan merge to the whole bake byte for byte"
else
  fail "shards from the plan" "a shard or the merge failed, or the merged file differs from the whole bake"
fi
"$CAUSTIC_BAKE" "$CAUSTICS_DATA_DIR/scenes/ring.json" --settings "$settings" --write-shard-plan "$tmp/ring.shardplan" -q ||
  fail "ring's plan" "exit $?"
rc=0
"$CAUSTIC_BAKE" "$scene" --settings "$settings" --shard 1/3 --shard-plan "$tmp/ring.shardplan" -o "$tmp/wrong.vdb" \
  2>"$tmp/stderr" || rc=$?
if [ $rc -eq 1 ] && [ ! -e "$tmp/wrong.vdb" ] && grep -q "ring.shardplan: shard plan refused: made for another scene" "$tmp/stderr"; then
  pass "a plan of another scene is refused"
else
  fail "another scene's plan" "exit $rc (expected 1, the plan named and nothing written)"
fi

echo "$((cases - failures)) of $cases cases passed"
[ $failures -eq 0 ]
