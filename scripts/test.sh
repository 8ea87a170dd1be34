#!/usr/bin/env bash
# The test command (README, .ci/run): set up if needed, then the whole suite on loopback-only DDS.
#   ./scripts/test.sh [pytest args]
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh || { echo "test: set-up failed" >&2; exit 1; }
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST   # every rclpy process stays on loopback
export ROS_PYTHON_CHECK_FIELDS=1                 # rosidl checks array lengths (off by default in Jazzy)
export PYTHONDONTWRITEBYTECODE=1
cleanup() { .venv/bin/fastdds shm clean >/dev/null 2>&1 || true; }
trap cleanup EXIT
.venv/bin/python -m pytest tests -q -p no:cacheprovider "$@"
