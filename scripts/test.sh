#!/usr/bin/env bash
# THE test command: set-up (idempotent), environment, then pytest on tests/.
#   ./scripts/test.sh [pytest args...]      e.g. ./scripts/test.sh -k layout -x
# Exit code is pytest's.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

bash "$REPO/scripts/setup.sh"
# shellcheck disable=SC1091
source "$REPO/scripts/env.sh"

# Keep this run's DDS traffic apart from other ROS processes on the machine
# (discovery is LOCALHOST already); 1..100 are valid on Linux.
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
    export ROS_DOMAIN_ID=$(( ($$ % 100) + 1 ))
fi
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"

cd "$REPO"
exec python -m pytest tests/ -q --durations=10 "$@"
