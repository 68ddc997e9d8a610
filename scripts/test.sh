#!/usr/bin/env bash
# Set up (idempotent) and run the whole test suite. Extra arguments go to pytest.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$repo/scripts/setup.sh"
"$repo/scripts/foxglove_client.sh"  # the official Foxglove client of the bridge's tests (npm ci)
cd "$repo"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
exec "$repo/.venv/bin/python" -m pytest tests "$@"
