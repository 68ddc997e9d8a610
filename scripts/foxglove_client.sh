#!/usr/bin/env bash
# Installs the Foxglove WebSocket client the tests and bench/bench_foxglove.py drive the bridge with
# (tests/foxglove_client: @foxglove/ws-protocol, @foxglove/rosmsg, @foxglove/rosmsg2-serialization,
# ws; exact versions in its package-lock.json) with `npm ci`. Idempotent and offline-safe: when
# node_modules was installed from the same package-lock.json, nothing is run.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
client="$repo/tests/foxglove_client"
stamp="$client/node_modules/.jlo-package-lock.json"
if [ -f "$stamp" ] && cmp -s "$client/package-lock.json" "$stamp"; then
  exit 0
fi
if ! command -v npm >/dev/null 2>&1; then
  echo "[foxglove client] npm not found: install Node.js 20 and npm (the bridge's tests use the official npm client)" >&2
  exit 2
fi
echo "[foxglove client] npm ci in $client"
(cd "$client" && npm ci --no-audit --no-fund --loglevel=error)
cp "$client/package-lock.json" "$stamp"
