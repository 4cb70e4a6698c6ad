#!/usr/bin/env bash
# ctree against a stack on mutual TLS (issue 10): `ctree stack up --tls-dir` starts the six
# services with certificates from scripts/make_certs.sh, later commands find the directory
# in stack.json and call as "operator"; a viewer is refused an action, a plaintext client gets
# no connection, and a non-loopback stack without certificates is refused before it starts.
#   ctree_tls_test.sh CTREE SOURCE_DIR
set -euo pipefail
ctree=$1
src=$2
tmp=$(mktemp -d)
data=$tmp/stack
cleanup() { "$ctree" stack down --data "$data" > /dev/null 2>&1 || true; rm -rf "$tmp"; }
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; for f in "$data"/logs/*.log; do echo "== $f" >&2; tail -5 "$f" >&2; done; exit 1; }

"$src"/scripts/make_certs.sh "$tmp/certs" > /dev/null
# Below the kernel's ephemeral range (32768-60999), so no side-by-side test holds the ports.
base=$((20000 + RANDOM % 12000))
"$ctree" stack up --data "$data" --base-port "$base" --tls-dir "$tmp/certs" > "$tmp/up.txt" || fail "stack up --tls-dir"
grep -q '"tls_dir"' "$data/stack.json" || fail "stack.json keeps the certificates' directory"
for s in store concept policy ingest trainer gateway labeler; do
  grep -q '"tls":true' "$data/logs/$s.log" || fail "$s serves TLS"
done
[[ $("$ctree" stack status --data "$data" | grep -c SERVING) == 7 ]] || fail "stack status over TLS"
# ctree health: the containers' probe (docker/healthcheck.sh, deploy/k8s), with a service's own certificate.
"$ctree" health "127.0.0.1:$((base + 3))" --tls-dir "$tmp/certs" --identity store | grep -q "SERVING" \
  || fail "ctree health over TLS"
if "$ctree" health "127.0.0.1:$((base + 3))" > /dev/null 2>&1; then fail "ctree health in plaintext against TLS said healthy"; fi
if "$ctree" health "127.0.0.1:$((base + 9))" --tls-dir "$tmp/certs" 2> "$tmp/health.txt"; then
  fail "ctree health with nothing listening said healthy"
fi
grep -q "is not serving: UNREACHABLE" "$tmp/health.txt" || fail "health failure text: $(cat "$tmp/health.txt")"
"$ctree" health 2> "$tmp/health.txt" && fail "ctree health without an address"
grep -q "usage: ctree health ADDR" "$tmp/health.txt" || fail "health usage: $(cat "$tmp/health.txt")"

"$ctree" estop --data "$data" --robot panda-1 --reason "cli test" > /dev/null || fail "operator e-stop"
if "$ctree" estop --data "$data" --identity viewer --reset --robot panda-1 2> "$tmp/viewer.txt"; then
  fail "a viewer reset the e-stop"
fi
grep -q "role viewer (viewer) may not call /concepttree.v1.GatewayService/ResetEStop" "$tmp/viewer.txt" \
  || fail "the viewer's refusal names the role and the method: $(cat "$tmp/viewer.txt")"
"$ctree" robots --data "$data" | grep -q "LATCHED" || fail "the refused reset changed nothing"
"$ctree" estop --data "$data" --reset --robot panda-1 --reason "checked" > "$tmp/reset.txt" || fail "operator reset"
grep -q "by operator" "$tmp/reset.txt" || fail "the reset names the certificate's operator: $(cat "$tmp/reset.txt")"
grep -q '"operator_id": "operator"' "$data/gateway_estop.json" || fail "the latch file records who reset it"
if "$ctree" robots --gateway "127.0.0.1:$((base + 5))" > /dev/null 2> "$tmp/plain.txt"; then
  fail "a plaintext client was served"
fi
grep -q "does it need TLS certificates" "$tmp/plain.txt" || fail "plaintext refusal hint: $(cat "$tmp/plain.txt")"
grep -q '"event":"security_denied"' "$data/logs/gateway.log" || fail "the refusal is a security event"

if "$ctree" stack up --data "$tmp/open" --host 0.0.0.0 --base-port "$((base + 10))" 2> "$tmp/open.txt"; then
  fail "a non-loopback stack started without certificates"
fi
grep -q "needs --tls-dir" "$tmp/open.txt" || fail "non-loopback refusal: $(cat "$tmp/open.txt")"
echo "ctree over mutual TLS: ok"
