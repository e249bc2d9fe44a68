#!/usr/bin/env bash
# Idempotent set-up of everything rbfntsm needs, on a fresh machine or an old one:
#   1. .venv (python3 -m venv) if missing or broken;
#   2. pip install -r requirements.txt, only when its hash differs from the
#      stamp kept in .venv (so a re-run costs nothing here);
#   3. colcon build of ros2_ws (a no-op rebuild takes a few seconds).
#
# Build mode (RBFNTSM_BUILD):
#   symlink  colcon build --symlink-install: edits to Python sources are live
#            without a rebuild (default on a developer machine);
#   install  plain colcon build: modules are copied into ros2_ws/install, so
#            packaging mistakes (a subpackage without __init__.py, a missing
#            data file) show up (default when CI=true).
# colcon runs again whenever any file under ros2_ws/src or config/ changed
# (hash stamp in ros2_ws/install), so adding an entry point, a package or a
# config YAML is picked up; scripts/test.sh and scripts/run.sh always run this.
# RBFNTSM_FORCE_BUILD=1 forces the colcon build.
#
# Other knobs: PYTHON (interpreter for the venv, default python3),
# RBFNTSM_VENV (default <repo>/.venv).
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${RBFNTSM_VENV:-$REPO/.venv}"
WS="$REPO/ros2_ws"
PY="${PYTHON:-python3}"
STAMP="$VENV/.rbfntsm-requirements.sha256"

if [ -z "${RBFNTSM_BUILD:-}" ]; then
    if [ "${CI:-}" = "true" ]; then RBFNTSM_BUILD=install; else RBFNTSM_BUILD=symlink; fi
fi
case "$RBFNTSM_BUILD" in
    symlink) COLCON_MODE=(--symlink-install) ;;
    install) COLCON_MODE=() ;;
    *) echo "[setup] RBFNTSM_BUILD must be 'symlink' or 'install', not '$RBFNTSM_BUILD'" >&2; exit 2 ;;
esac

log() { printf '[setup] %s\n' "$*"; }
on_err() {  # never fail silently (but leave the `set +e` sections alone)
    local rc=$? line=$1
    case $- in *e*) echo "[setup] FAILED (exit $rc) at scripts/setup.sh line $line: $BASH_COMMAND" >&2; exit "$rc" ;; esac
}
trap 'on_err $LINENO' ERR
t_start=$SECONDS

# One set-up at a time per checkout (run.sh and test.sh may start together).
if command -v flock >/dev/null 2>&1; then
    exec 9>"$REPO/.stamp-setup.lock"
    flock 9
fi

# --- 1. virtual environment --------------------------------------------------
if ! "$VENV/bin/python" -c 'import sys' >/dev/null 2>&1; then
    command -v "$PY" >/dev/null 2>&1 || { echo "[setup] '$PY' not found; Python 3.11 is needed" >&2; exit 1; }
    log "creating $VENV with $("$PY" --version 2>&1)"
    rm -rf "$VENV"
    "$PY" -m venv "$VENV"
fi
pyver="$("$VENV/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
if [ "$pyver" != "3.11" ]; then
    log "warning: .venv has Python $pyver; requirements.txt is pinned for Python 3.11"
fi

# --- 2. pip requirements (only when requirements.txt changed) ----------------
want="$(sha256sum "$REPO/requirements.txt" | cut -d' ' -f1)"
have="$(cat "$STAMP" 2>/dev/null || true)"
if [ "$want" != "$have" ]; then
    log "pip install -r requirements.txt ..."
    t0=$SECONDS
    set +e
    # The machine's pip config names local indexes that pip warns about on
    # every run ("Location 'file:///...' is ignored"): drop just those lines.
    "$VENV/bin/python" -m pip install -q --disable-pip-version-check \
        -r "$REPO/requirements.txt" 2>&1 \
        | grep -v -E "Location 'file:[^']*' is ignored"
    rc=${PIPESTATUS[0]}
    set -e
    if [ "$rc" -ne 0 ]; then
        echo "[setup] pip install failed (exit $rc)" >&2
        exit "$rc"
    fi
    echo "$want" > "$STAMP"
    log "requirements installed in $((SECONDS - t0)) s"
else
    log "requirements.txt unchanged since last install (stamp in $STAMP)"
fi

# --- 3. colcon build ------------------------------------------------------------
# Build from a clean ROS environment: drop this workspace's own install from
# the prefix paths (left there when env.sh was sourced in the calling shell),
# so colcon does not treat the old install as an underlay.
strip_ws() {  # strip_ws VALUE -> VALUE without entries under $WS/install
    local out="" p
    local IFS=:
    for p in $1; do
        case "$p" in "$WS/install"|"$WS/install/"*|"") continue ;; esac
        out="${out:+$out:}$p"
    done
    printf '%s' "$out"
}
# Skip colcon when nothing it reads has changed since the last good build:
# the stamp hashes every file under ros2_ws/src and config/, the build mode
# and the requirements. It lives in ros2_ws/install, so wiping install/ (or
# RBFNTSM_FORCE_BUILD=1) forces a build.
BUILD_STAMP="$WS/install/.rbfntsm-build.sha256"
src_hash="$(
    {
        echo "mode=$RBFNTSM_BUILD venv=$VENV req=$want"
        for d in "$WS/src" "$REPO/config"; do
            [ -d "$d" ] || continue
            find "$d" \( -name __pycache__ -o -name '*.egg-info' \) -prune \
                -o \( -type f -o -type l \) ! -name '*.pyc' -print0
        done | LC_ALL=C sort -z | xargs -0 -r sha256sum
    } | sha256sum | cut -d' ' -f1
)"
installed_ok=1
for pkg_xml in "$WS"/src/*/package.xml; do
    pkg="$(basename "$(dirname "$pkg_xml")")"
    [ -e "$WS/install/$pkg/share/ament_index/resource_index/packages/$pkg" ] || installed_ok=0
done
[ -f "$WS/install/local_setup.bash" ] || installed_ok=0
if [ "${RBFNTSM_FORCE_BUILD:-0}" != 1 ] && [ "$installed_ok" = 1 ] \
        && [ "$(cat "$BUILD_STAMP" 2>/dev/null || true)" = "$src_hash" ]; then
    log "ros2_ws/src and config/ unchanged since the last build: colcon skipped; set-up took $((SECONDS - t_start)) s"
    exit 0
fi

t0=$SECONDS
log "colcon build ($RBFNTSM_BUILD) of ros2_ws ..."
set +e
(
    cd "$WS"
    export AMENT_PREFIX_PATH="$(strip_ws "${AMENT_PREFIX_PATH:-}")"
    export COLCON_PREFIX_PATH="$(strip_ws "${COLCON_PREFIX_PATH:-}")"
    export PYTHONPATH="$(strip_ws "${PYTHONPATH:-}")"
    [ -n "$AMENT_PREFIX_PATH" ] || unset AMENT_PREFIX_PATH
    [ -n "$COLCON_PREFIX_PATH" ] || unset COLCON_PREFIX_PATH
    [ -n "$PYTHONPATH" ] || unset PYTHONPATH
    # PYTHONDONTWRITEBYTECODE only makes setuptools warn on every package.
    unset PYTHONDONTWRITEBYTECODE
    # Progress lines (Starting/Finished/Summary) and the stderr of a failing
    # package; no live status bar, no desktop notifications.
    "$VENV/bin/colcon" build "${COLCON_MODE[@]}" \
        --event-handlers console_direct- console_stderr+ status- desktop_notification- \
        2>&1
)
rc=$?
set -e
if [ "$rc" -ne 0 ]; then
    echo "[setup] colcon build failed (exit $rc); full logs in $WS/log/latest_build" >&2
    exit "$rc"
fi
echo "$src_hash" > "$BUILD_STAMP"
log "colcon build done in $((SECONDS - t0)) s; set-up took $((SECONDS - t_start)) s"
