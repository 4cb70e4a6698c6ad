#!/usr/bin/env bash
# The compose deployment, run for real: builds the local base image and the ConceptTree image
# (both cached), brings deploy/docker-compose.yml up with mutual TLS on the host's loopback
# (deploy/docker-compose.hostnet.yml), drives the demo's flow against the containers with the
# host's ctree — record through the camera path, label through the labeler and the simulated
# VLM, train over RPC, evaluate closed-loop, audit — restarts the store container in the middle
# of an episode and checks that nothing it had acknowledged is lost, then `down -v`.
#
#   scripts/compose-test.sh [--keep]     (as root; scripts/test.sh runs it when CT_DOCKER=1)
#
# --keep leaves the stack up for a look (docker-compose -p ct-compose-test ... down -v after).
# A Docker engine that is not running is started here (dockerd, data root CT_DOCKER_ROOT,
# default /var/lib/docker) and stopped again at the end. CT_COMPOSE_BASE_PORT (default 53051)
# moves the eight loopback ports. Prints each phase's time.
set -euo pipefail
cd "$(dirname "$0")/.."

keep=0
[[ ${1:-} == --keep ]] && keep=1
[[ $(id -u) -eq 0 ]] || { echo "compose-test.sh: needs root (debootstrap, dockerd)" >&2; exit 1; }
scripts/setup.sh --docker >/dev/null
docker=/usr/bin/docker   # Debian's client: BuildKit is built in (a newer client elsewhere on PATH may need buildx)
export CT_DOCKER_CLI=$docker

build=${CT_BUILD_DIR:-build}
ctree=$build/bin/ctree
if [[ ! -x $ctree ]]; then  # the host's ctree drives the containers
  scripts/setup.sh --build
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
  cmake --build "$build" --target ctree
fi
base=${CT_COMPOSE_BASE_PORT:-53051}
export CT_PORT_INGEST=$base CT_PORT_CONCEPT=$((base + 1)) CT_PORT_POLICY=$((base + 2)) CT_PORT_STORE=$((base + 3))
export CT_PORT_TRAINER=$((base + 4)) CT_PORT_GATEWAY=$((base + 5)) CT_PORT_LABELER=$((base + 6)) CT_PORT_VLM=$((base + 7))
work=$(mktemp -d /tmp/ct-compose.XXXXXX)
export CT_CERTS=$work/certs CT_IMAGE=concepttree:dev
project=ct-compose-test
# deploy/docker-compose.yml with the host-network override, rendered by compose itself; the
# loopback port publishing is dropped from the render because Docker refuses published ports on
# a container in the host's network namespace (the services bind 127.0.0.1 there directly).
compose=(docker-compose -p "$project" -f "$work/compose.yml")
render_compose() {
  docker-compose -p "$project" -f deploy/docker-compose.yml -f deploy/docker-compose.hostnet.yml --profile sim config \
    | /usr/bin/python3 -c '
import sys, yaml
doc = yaml.safe_load(sys.stdin)
for svc in doc["services"].values():
    if svc.get("network_mode") == "host":
        svc.pop("ports", None)
yaml.safe_dump(doc, sys.stdout, sort_keys=False)' > "$work/compose.yml"
}
data=$work/ctree
A=(--data "$data")
started_dockerd=""
downed=0
timings=()

phase_start=$SECONDS
phase() {  # phase NAME: close the previous phase's timing
  timings+=("$(printf '%-28s %5d s' "$1" $((SECONDS - phase_start)))")
  phase_start=$SECONDS
}
cleanup() {
  local rc=$?
  set +e
  if [[ $rc -ne 0 ]]; then
    echo "compose-test.sh: FAILED (rc $rc); the containers' last log lines:" >&2
    "${compose[@]}" --profile sim logs --no-color --tail 15 >&2 2>&1
  fi
  if [[ $downed == 0 && ( $keep == 0 || $rc -ne 0 ) ]]; then
    "${compose[@]}" --profile sim down -v --timeout 15 >/dev/null 2>&1
  fi
  if [[ -n $started_dockerd ]]; then
    kill "$started_dockerd" 2>/dev/null
    for _ in $(seq 1 50); do kill -0 "$started_dockerd" 2>/dev/null || break; sleep 0.2; done
  fi
  [[ $keep == 1 && $rc -eq 0 ]] || rm -rf "$work"
  exit $rc
}
trap cleanup EXIT
trap 'exit 130' INT TERM

if ! $docker info >/dev/null 2>&1; then
  echo "== starting dockerd (stopped again at the end)"
  dockerd --data-root "${CT_DOCKER_ROOT:-/var/lib/docker}" > "$work/dockerd.log" 2>&1 &
  started_dockerd=$!
  for _ in $(seq 1 100); do $docker info >/dev/null 2>&1 && break; sleep 0.3; done
  $docker info >/dev/null 2>&1 || { tail -20 "$work/dockerd.log" >&2; echo "compose-test.sh: dockerd did not start" >&2; exit 1; }
fi
phase "engine"

echo "== base image (scripts/docker-base.sh) and the ConceptTree image"
scripts/docker-base.sh
phase "base image"
DOCKER_BUILDKIT=1 $docker build --network host --progress plain -f docker/Dockerfile -t "$CT_IMAGE" . > "$work/build.log" 2>&1 \
  || { tail -40 "$work/build.log" >&2; echo "compose-test.sh: docker build failed" >&2; exit 1; }
$docker image inspect -f 'image {{.RepoTags}} {{.Size}} bytes' "$CT_IMAGE"
phase "image build"

echo "== certificates (scripts/make_certs.sh; readable by the containers' uid 10001)"
scripts/make_certs.sh "$CT_CERTS" store:service concept:service policy:service ingest:service trainer:service \
  gateway:service labeler:service operator:operator viewer:viewer panda-1:controller panda-rec:controller >/dev/null
chown -R 10001:10001 "$CT_CERTS"

wait_healthy() {  # every running container of the project healthy (or without a health check)
  local deadline=$((SECONDS + 120)) unhealthy
  while true; do
    unhealthy=$($docker ps --filter "label=com.docker.compose.project=$project" --format '{{.Names}} {{.Status}}' \
      | grep -v '(healthy)' | grep -E '\((starting|unhealthy)\)|Restarting' || true)
    [[ -z $unhealthy ]] && return 0
    if [[ $SECONDS -ge $deadline ]]; then echo "compose-test.sh: not healthy after 120 s: $unhealthy" >&2; return 1; fi
    sleep 1
  done
}
wait_robot() {
  for _ in $(seq 1 150); do
    $ctree robots "${A[@]}" 2>/dev/null | grep "^$1 .*yes" >/dev/null && return 0
    sleep 0.2
  done
  echo "compose-test.sh: the simulated controller '$1' did not connect" >&2
  return 1
}

render_compose
echo "== docker-compose up (seven services, mutual TLS, loopback ports $base..$((base + 7)))"
"${compose[@]}" up -d
wait_healthy
"${compose[@]}" ps
mkdir -p "$data"
cat > "$data/stack.json" <<EOF
{"ingest": "127.0.0.1:$CT_PORT_INGEST", "concept": "127.0.0.1:$CT_PORT_CONCEPT", "policy": "127.0.0.1:$CT_PORT_POLICY",
 "store": "127.0.0.1:$CT_PORT_STORE", "trainer": "127.0.0.1:$CT_PORT_TRAINER", "gateway": "127.0.0.1:$CT_PORT_GATEWAY",
 "labeler": "127.0.0.1:$CT_PORT_LABELER", "tls_dir": "$CT_CERTS"}
EOF
for port in $CT_PORT_STORE $CT_PORT_CONCEPT $CT_PORT_POLICY $CT_PORT_INGEST $CT_PORT_TRAINER $CT_PORT_GATEWAY $CT_PORT_LABELER; do
  $ctree health "127.0.0.1:$port" --tls-dir "$CT_CERTS"
done
phase "up + healthy"

task=heat-bread
echo "== record 2 training episodes through the camera path, label them through the labeler"
$ctree store init-task "${A[@]}" --task "$task"
"${compose[@]}" --profile sim up -d sim-recorder
wait_robot panda-rec
for e in 1 2; do
  $ctree episode run "${A[@]}" --task "$task" --robot panda-rec --mode record --split train \
    --episode-id "$task-train-$e" | tail -1
done
$ctree label "${A[@]}" --task "$task" --endpoint "http://127.0.0.1:$CT_PORT_VLM/v1" --model sim-vlm-v1 \
  --annotator sim-vlm --rate 50 | tail -2
"${compose[@]}" --profile sim stop sim-recorder >/dev/null 2>&1
phase "record + label"

echo "== train over RPC (the trainer container) and activate"
$ctree train "${A[@]}" --task "$task" --steps 300 --seed 0 --activate | tail -3
phase "train"

echo "== evaluate closed-loop (the simulated Panda in a container), restarting the store mid-episode"
"${compose[@]}" --profile sim up -d sim-controller
wait_robot panda-1
$ctree episode run "${A[@]}" --task "$task" --robot panda-1 --mode evaluation --episode-id "$task-eval-1" \
  > "$work/eval-1.txt"
grep -o 'completion rate: [0-9.]*' "$work/eval-1.txt"
$ctree audit "${A[@]}" --episode "$task-eval-1" --paths | head -12
$ctree episode run "${A[@]}" --task "$task" --robot panda-1 --mode evaluation --episode-id "$task-eval-2" \
  > "$work/eval-2.txt" 2>&1 &
run_pid=$!
# Once two steps of the episode are done, copy what the store holds (an online backup: exactly
# what it has acknowledged) and restart it under the running episode.
steps_done=0
for _ in $(seq 1 300); do
  kill -0 "$run_pid" 2>/dev/null || break
  report=$($ctree episode report "${A[@]}" "$task-eval-2" 2>/dev/null || true)
  steps_done=$(grep -cE '^[0-9]+ .* SUCCEEDED ' <<< "$report" || true)
  [[ $steps_done -ge 2 ]] && break
  sleep 0.2
done
if [[ $steps_done -lt 2 ]]; then
  echo "compose-test.sh: $task-eval-2 ended or stalled before its second step; no restart to test" >&2
  exit 1
fi
$ctree store backup "${A[@]}" --out "$work/before.db" >/dev/null
echo "   restarting the store container (SIGTERM, 15 s grace) at step $steps_done of $task-eval-2"
"${compose[@]}" restart --timeout 15 store
wait_healthy
# The gateway fails closed while the store is away: the episode ends, or pauses with a reason
# and is resumed here, in bounded time.
for _ in $(seq 1 120); do
  kill -0 "$run_pid" 2>/dev/null || break
  if $ctree episode report "${A[@]}" "$task-eval-2" 2>/dev/null | grep -qi 'paused'; then
    $ctree episode resume "${A[@]}" "$task-eval-2" >/dev/null 2>&1 || true
  fi
  sleep 1
done
if kill -0 "$run_pid" 2>/dev/null; then
  $ctree episode abort "${A[@]}" "$task-eval-2" || true
  wait "$run_pid" || true
  echo "compose-test.sh: $task-eval-2 did not finish within 120 s of the store's restart" >&2
  exit 1
fi
wait "$run_pid" || true
tail -2 "$work/eval-2.txt"
$ctree episode commands "${A[@]}" "$task-eval-2" | tail -4
$ctree store backup "${A[@]}" --out "$work/after.db" >/dev/null
phase "evaluate + store restart"

echo "== nothing the store had acknowledged before the restart is lost"
[[ $(sqlite3 "$work/after.db" 'PRAGMA integrity_check') == ok ]] || { echo "integrity_check failed" >&2; exit 1; }
lost=0
for table in $(sqlite3 "$work/before.db" "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE 'sqlite_%'"); do
  n=$(sqlite3 "$work/after.db" "ATTACH '$work/before.db' AS b;
      SELECT count(*) FROM b.\"$table\" WHERE rowid NOT IN (SELECT rowid FROM main.\"$table\")")
  rows=$(sqlite3 "$work/before.db" "SELECT count(*) FROM \"$table\"")
  [[ $rows -gt 0 ]] && printf '   %-28s %6d rows before, %d missing after\n' "$table" "$rows" "$n"
  lost=$((lost + n))
done
[[ $lost -eq 0 ]] || { echo "compose-test.sh: $lost acknowledged rows lost across the store's restart" >&2; exit 1; }
$ctree audit "${A[@]}" --limit 100000 | tail -1
phase "checks"

"${compose[@]}" --profile sim down -v --timeout 15 >/dev/null 2>&1
phase "down -v"
downed=1
echo "== compose-test.sh passed; timings:"
printf '   %s\n' "${timings[@]}"
echo "   total                        $SECONDS s"
