#!/bin/sh
# The image's HEALTHCHECK: the gRPC health of the service in this container, through `ctree health`.
# CT_HEALTH_ADDR: the address the service listens on (unset: nothing to check, e.g. the simulated
# controller or a one-off ctree container). CT_TLS_DIR / CT_IDENTITY: its mutual-TLS material.
[ -n "${CT_HEALTH_ADDR:-}" ] || exit 0
if [ -n "${CT_TLS_DIR:-}" ]; then
  exec ctree health "$CT_HEALTH_ADDR" --tls-dir "$CT_TLS_DIR" --identity "${CT_IDENTITY:-operator}" --timeout-ms 2000
fi
exec ctree health "$CT_HEALTH_ADDR" --timeout-ms 2000
