#!/usr/bin/env bash
# A one-node Slurm cluster runs tools/slurm/submit (issue 29 item 5): 3 frames x 4 shards of the
# animated data/scenes/glass_sphere_moving.gltf (coarse settings): a plan array (one shard plan per
# frame), per frame a shard array that depends on its plan and a merge job that depends on the
# shards; every merged frame must equal the same frame baked on this machine, byte for byte.
#
# The cluster is Debian's slurm-wlm (slurmctld, slurmd; auth/none, no munge, no systemd), started
# here in a network namespace of its own (unshare --net: only its loopback, so the daemons, which
# bind every address, listen on 127.0.0.1 and nothing else can reach them), with its state, spool
# and logs in a temporary folder. The daemons are stopped by their process ids when the test ends
# or fails (a trap on EXIT), never by name. Skipped (exit 77) where slurmctld or unshare is missing.
#
# Environment: CAUSTIC_BAKE, CAUSTIC_MERGE (binaries), CAUSTICS_DATA_DIR (data/), CAUSTICS_TOOLS
# (tools/), SLURM_TEST_TIMEOUT (seconds for the jobs, default 300).
set -u

: "${CAUSTIC_BAKE:?set CAUSTIC_BAKE to the caustic-bake binary}"
: "${CAUSTIC_MERGE:?set CAUSTIC_MERGE to the caustic-merge binary}"
: "${CAUSTICS_DATA_DIR:?set CAUSTICS_DATA_DIR to the data folder}"
: "${CAUSTICS_TOOLS:?set CAUSTICS_TOOLS to the tools folder}"

for program in slurmctld slurmd sbatch squeue sinfo unshare ip; do
  if ! command -v "$program" >/dev/null 2>&1 && [ ! -x "/usr/sbin/$program" ]; then
    echo "SKIP: $program is not installed (tools/setup installs slurmctld, slurmd, slurm-client, iproute2)"
    exit 77
  fi
done
export PATH="$PATH:/usr/sbin"

# Into a network namespace of our own first (root only).
if [ -z "${CAUSTICS_SLURM_NETNS:-}" ]; then
  if ! unshare --net true 2>/dev/null; then
    echo "SKIP: cannot make a network namespace here (unshare --net needs root)"
    exit 77
  fi
  CAUSTICS_SLURM_NETNS=1 exec unshare --net bash "${BASH_SOURCE[0]}" "$@"
fi
ip link set lo up || { echo "FAIL: cannot bring up the namespace's loopback"; exit 1; }

tmp=$(mktemp -d "${TMPDIR:-/tmp}/caustics-slurm.XXXXXX") || { echo "FAIL: mktemp -d"; exit 1; }
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null; done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null
    wait "$pid" 2>/dev/null
  done
  rm -rf "$tmp"
}
trap cleanup EXIT
fail() {
  echo "FAIL $1"
  for log in "$tmp"/log/*.log "$tmp"/out/slurm-logs/*; do
    [ -s "$log" ] && { echo "---- $log"; tail -n 15 "$log"; }
  done
  exit 1
}

host=$(hostname -s)
mkdir -p "$tmp/state" "$tmp/spool" "$tmp/log" "$tmp/out" "$tmp/local"
cat >"$tmp/slurm.conf" <<CONF
ClusterName=caustics-test
# With IPv4 alone Slurm resolves even 127.0.0.1 with getaddrinfo(AF_INET, AI_ADDRCONFIG), which
# glibc refuses where the only IPv4 address is the loopback's (this namespace); AF_UNSPEC works.
CommunicationParameters=EnableIPv6
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=6817
SlurmdPort=6818
SlurmUser=root
SlurmdUser=root
AuthType=auth/none
CredType=cred/none
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
ProctrackType=proctrack/pgid
TaskPlugin=task/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
MinJobAge=600
NodeName=$host NodeAddr=127.0.0.1 CPUs=2 RealMemory=2000 State=UNKNOWN
PartitionName=caustics Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$tmp/slurm.conf"

t0=$SECONDS
slurmctld -D -f "$SLURM_CONF" >"$tmp/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" -N "$host" >"$tmp/log/slurmd.out" 2>&1 &
pids+=($!)
up=0
for _ in $(seq 100); do
  if timeout 5 sinfo -h -o '%T' 2>/dev/null | grep -q idle; then up=1; break; fi
  sleep 0.3
done
[ $up = 1 ] || fail "the cluster did not come up in 30 s"
echo "PASS cluster up in $((SECONDS - t0)) s (slurmctld pid ${pids[0]}, slurmd pid ${pids[1]})"

scene="$CAUSTICS_DATA_DIR/scenes/glass_sphere_moving.gltf"
settings="$tmp/settings.json"
printf '{"voxel_size": 0.04, "light_image_resolution": 16, "light_image_max_level": 2, "max_specular_events": 8}' >"$settings"
if ! "$CAUSTICS_TOOLS/slurm/submit" "$scene" --frames 1-3 --shards 4 -o "$tmp/out/caustics.####.vdb" \
  --bake "$CAUSTIC_BAKE" --merge "$CAUSTIC_MERGE" -- --settings "$settings" -q >"$tmp/submit.out" 2>&1; then
  cat "$tmp/submit.out"
  fail "tools/slurm/submit failed"
fi
sed 's/^/    submit| /' "$tmp/submit.out"
jobs=$(grep -o 'job [0-9]*' "$tmp/submit.out" | awk '{print $2}' | paste -sd,)
t1=$SECONDS
timeout="${SLURM_TEST_TIMEOUT:-300}"
while [ -n "$(timeout 10 squeue -h -j "$jobs" 2>&1)" ]; do
  [ $((SECONDS - t1)) -lt "$timeout" ] || fail "the jobs did not finish in $timeout s"
  sleep 1
done
echo "PASS 12 bake tasks and 3 merges finished in $((SECONDS - t1)) s"

failures=0
for f in 0001 0002 0003; do
  n=$((10#$f))
  "$CAUSTIC_BAKE" "$scene" --settings "$settings" --frames "$n-$n" -o "$tmp/local/caustics.####.vdb" -q ||
    fail "the local bake of frame $n"
  if [ ! -s "$tmp/out/caustics.$f.vdb" ]; then
    echo "FAIL frame $n: the cluster wrote no caustics.$f.vdb"; failures=$((failures + 1))
  elif ! cmp -s "$tmp/out/caustics.$f.vdb" "$tmp/local/caustics.$f.vdb"; then
    echo "FAIL frame $n: the merged file differs from the local bake"; failures=$((failures + 1))
  else
    echo "PASS frame $n: merged from 4 shards on the cluster = the local bake, byte for byte"
  fi
done
left=$(find "$tmp/out" -maxdepth 1 \( -name '*.shard-*' -o -name '*.shardplan' \) | wc -l)
[ "$left" -eq 0 ] && echo "PASS the merges removed their shards and plans" || { echo "FAIL $left shard or plan files left"; failures=$((failures + 1)); }
grep -q "plan array: job" "$tmp/submit.out" && echo "PASS the shards were baked from shard plans" ||
  { echo "FAIL submit made no plan array"; failures=$((failures + 1)); }
[ $failures -eq 0 ] || fail "$failures checks"
echo "slurm test: $((SECONDS - t0)) s in all"
