#!/usr/bin/env bash
# THE main command: set-up (idempotent), environment, then the main job.
#   ./scripts/run.sh [extra args...]
# Extra args are appended to the default command line, so later options win
# (e.g. ./scripts/run.sh --law rbfntsm --out results/try1).
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

bash "$REPO/scripts/setup.sh"
# shellcheck disable=SC1091
source "$REPO/scripts/env.sh"

cd "$REPO"
if ! command -v rbfntsm-run >/dev/null 2>&1; then
    echo "[run] rbfntsm-run is not installed (ros2_ws/install/arm_sim/lib/arm_sim/)" >&2
    exit 127
fi
exec rbfntsm-run --config config/paper_2dof_stable.yaml --law ntsmc,rbfntsmstw --out results/closed_loop "$@"
