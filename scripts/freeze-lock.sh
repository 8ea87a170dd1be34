#!/usr/bin/env bash
# Regenerate requirements-lock.txt (full transitive pins) from the current .venv.
# Only real .dist-info distributions are listed: the ros-* wheels also ship stale
# *.egg-info stubs (e.g. "rclpy 7.1.5" inside ros-rclpy 7.1.6) that are not installable names.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
SITE="$(ls -d "$ROOT"/.venv/lib/python3.*/site-packages | head -1)"
{
  echo "# Full transitive pins (constraints file) of the tested venv. Regenerate with scripts/freeze-lock.sh."
  for d in "$SITE"/*.dist-info; do
    n="$(sed -n 's/^Name: //p' "$d/METADATA" | head -1 | tr -d '\r')"
    v="$(sed -n 's/^Version: //p' "$d/METADATA" | head -1 | tr -d '\r')"
    case "$n" in pip|setuptools|rollover) continue ;; esac
    # skip editable installs of local projects
    [ -f "$d/direct_url.json" ] && grep -q '"editable": *true' "$d/direct_url.json" && continue
    echo "$n==$v"
  done | sort -f
} > "$ROOT/requirements-lock.txt"
echo "wrote $ROOT/requirements-lock.txt ($(grep -vc '^#' "$ROOT/requirements-lock.txt") pins)"
