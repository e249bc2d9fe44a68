#!/usr/bin/env bash
# Idempotent set-up of everything rbfntsm needs, on a fresh machine or an old one:
#   1. .venv (python3 -m venv) if missing or broken;
#   2. pip install -r requirements.txt, only when its hash differs from the
#      stamp kept in .venv (so a re-run costs nothing here);
#   3. the ROS wheels' CMake export files: the include directories of the
#      machine that built the wheels rewritten to this venv's (see below; a
#      no-op once done, redone after a re-install brings the files back);
#   4. colcon build of the vendored interface packages under interfaces/
#      (control_msgs' subset) into interfaces/install, an underlay of ros2_ws,
#      only where no installed package provides them (a native Jazzy install
#      has the real control_msgs) and only when their sources changed;
#   5. colcon build of ros2_ws (a no-op rebuild takes a few seconds).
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
# The interfaces/ underlay is always a plain build (generated code only), with
# its own stamp in interfaces/install.
# RBFNTSM_FORCE_BUILD=1 forces both colcon builds.
#
# Other knobs: PYTHON (interpreter for the venv, default python3),
# RBFNTSM_VENV (default <repo>/.venv).
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${RBFNTSM_VENV:-$REPO/.venv}"
WS="$REPO/ros2_ws"
IFACES="$REPO/interfaces"
UNDERLAY="$IFACES/install"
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

# --- 3. the wheels' CMake export files -----------------------------------------
# The ros-jazzy-* wheels were built on a manylinux image whose Python is
# /opt/python/cp311-cp311, and the CMake export files of their message packages
# (.venv/share/<pkg>/cmake/export_<pkg>__rosidl_generator_pyExport.cmake) name
# that machine's include directories:
#   /opt/python/cp311-cp311/include/python3.11
#   /opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include
# CMake refuses an imported target whose include directory does not exist, so
# every rosidl_generate_interfaces depending on std_msgs, trajectory_msgs, ...
# (interfaces/control_msgs, ros2_ws/src/rbfntsm_msgs) would fail to configure.
# scripts/fix_wheel_cmake.py rewrites exactly those two paths to this venv's
# Python include directory and numpy.get_include(), and logs each file it
# rewrote. It runs on every set-up: a file without those paths is left alone
# (the second run rewrites nothing), and a re-install of the wheels (which
# brings the original files back) is fixed again here.
"$VENV/bin/python" "$REPO/scripts/fix_wheel_cmake.py" --prefix "$VENV" | sed 's/^/[setup] wheel cmake: /'

# --- colcon helpers ----------------------------------------------------------------
# Build from a clean ROS environment: drop this checkout's own installs
# (ros2_ws/install, interfaces/install) from the prefix paths (left there when
# env.sh was sourced in the calling shell), so colcon does not treat an old
# install as an underlay.
strip_ws() {  # strip_ws VALUE -> VALUE without entries under $WS/install or $UNDERLAY
    local out="" p
    local IFS=:
    for p in $1; do
        case "$p" in "$WS/install"|"$WS/install/"*|"$UNDERLAY"|"$UNDERLAY/"*|"") continue ;; esac
        out="${out:+$out:}$p"
    done
    printf '%s' "$out"
}
clean_ros_env() {  # in a subshell: the calling shell's ROS paths without our installs
    local var
    for var in AMENT_PREFIX_PATH CMAKE_PREFIX_PATH COLCON_PREFIX_PATH PYTHONPATH LD_LIBRARY_PATH; do
        export "$var=$(strip_ws "${!var:-}")"
        [ -n "${!var}" ] || unset "$var"
    done
    # PYTHONDONTWRITEBYTECODE only makes setuptools warn on every package.
    unset PYTHONDONTWRITEBYTECODE
}
venv_prefix_last() {  # the venv's ament index and CMake configs, after everything else
    # (the wheels' packages: rclpy, std_msgs, ament_cmake, rosidl_*, ...)
    export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VENV"
    export CMAKE_PREFIX_PATH="${CMAKE_PREFIX_PATH:+$CMAKE_PREFIX_PATH:}$VENV"
}
# Arguments for CMake (ament_cmake) packages: the venv's interpreter for
# rosidl_generator_py's FindPython3 (not /usr/bin/python3), no tests.
CMAKE_ARGS=(--cmake-args "-DPython3_EXECUTABLE=$VENV/bin/python" -DBUILD_TESTING=OFF)
colcon_build() {  # colcon_build ARGS...: colcon build, quiet; exit code colcon's
    # Progress lines (Starting/Finished/Summary) and the stderr of a failing
    # package; no live status bar, no desktop notifications. colcon warns that
    # the venv on AMENT_PREFIX_PATH has no local_setup.* (it is a pip prefix,
    # not a colcon install): that line alone is dropped.
    "$VENV/bin/colcon" build \
        --event-handlers console_direct- console_stderr+ status- desktop_notification- \
        "$@" 2>&1 \
        | grep -v -F "The path '$VENV' in the environment variable AMENT_PREFIX_PATH doesn't contain any 'local_setup.*' files."
    return "${PIPESTATUS[0]}"
}
hash_files() {  # hash_files DIR...: one hash of every file's path and content
    local d
    for d in "$@"; do
        [ -d "$d" ] || continue
        find "$d" \( -name __pycache__ -o -name '*.egg-info' \) -prune \
            -o \( -type f -o -type l \) ! -name '*.pyc' ! -name '*.so' -print0
    done | LC_ALL=C sort -z | xargs -0 -r sha256sum
}

# --- 4. vendored interface packages (interfaces/<pkg>) -> interfaces/install ---
# interfaces/control_msgs is the subset of control_msgs rbfntsm uses, copied
# from its Jazzy release (there is no pip wheel of it). It lives outside
# ros2_ws/src so that a native Jazzy workspace never shadows the real package,
# and it is built only where no installed package provides control_msgs
# (scripts/interfaces.sh decides; `bash scripts/interfaces.sh plan` shows it).
# Where the copy is not needed, an old interfaces/install is removed, so that
# env.sh cannot put the copy in front of the real package.
# shellcheck source=scripts/interfaces.sh
. "$REPO/scripts/interfaces.sh"
VENDORED=()
while read -r action pkg prefix; do
    case "$action" in
        build) VENDORED+=("$pkg") ;;
        skip) log "$pkg is installed in $prefix: interfaces/$pkg (the vendored copy) is not built" ;;
    esac
done < <(AMENT_PREFIX_PATH="$(strip_ws "${AMENT_PREFIX_PATH:-}")" rbfntsm_interface_plan)

UNDERLAY_STAMP="$UNDERLAY/.rbfntsm-build.sha256"
if [ "${#VENDORED[@]}" -eq 0 ]; then
    underlay_hash=none
    if [ -e "$UNDERLAY" ]; then
        log "removing interfaces/install (every vendored package is installed elsewhere)"
        rm -rf "$UNDERLAY" "$IFACES/build"
    fi
else
    underlay_hash="$(
        {
            echo "venv=$VENV req=$want packages=${VENDORED[*]}"
            hash_files "${VENDORED[@]/#/$IFACES/}"
        } | sha256sum | cut -d' ' -f1
    )"
    underlay_ok=1
    for pkg in "${VENDORED[@]}"; do
        [ -e "$UNDERLAY/$pkg/share/ament_index/resource_index/packages/$pkg" ] || underlay_ok=0
    done
    [ -f "$UNDERLAY/local_setup.bash" ] || underlay_ok=0
    if [ "${RBFNTSM_FORCE_BUILD:-0}" != 1 ] && [ "$underlay_ok" = 1 ] \
            && [ "$(cat "$UNDERLAY_STAMP" 2>/dev/null || true)" = "$underlay_hash" ]; then
        log "interfaces/ unchanged since the last build: colcon skipped for ${VENDORED[*]}"
    else
        t0=$SECONDS
        log "colcon build of the vendored ${VENDORED[*]} (interfaces/ -> interfaces/install) ..."
        set +e
        (
            cd "$IFACES"
            clean_ros_env
            venv_prefix_last
            # a fresh install: nothing left of a package no longer built here
            rm -rf "$UNDERLAY"
            colcon_build --base-paths "${VENDORED[@]}" --build-base build --install-base install \
                "${CMAKE_ARGS[@]}"
        )
        rc=$?
        set -e
        if [ "$rc" -ne 0 ]; then
            echo "[setup] colcon build of interfaces/ failed (exit $rc); full logs in $IFACES/log/latest_build" >&2
            exit "$rc"
        fi
        echo "$underlay_hash" > "$UNDERLAY_STAMP"
        log "interfaces built in $((SECONDS - t0)) s"
    fi
fi

# --- 5. colcon build of ros2_ws -----------------------------------------------
# Skip colcon when nothing it reads has changed since the last good build:
# the stamp hashes every file under ros2_ws/src and config/, the build mode,
# the requirements and the interfaces/ underlay's stamp (a rebuilt underlay
# rebuilds the workspace on top of it). It lives in ros2_ws/install, so
# wiping install/ (or RBFNTSM_FORCE_BUILD=1) forces a build.
BUILD_STAMP="$WS/install/.rbfntsm-build.sha256"
src_hash="$(
    {
        echo "mode=$RBFNTSM_BUILD venv=$VENV req=$want underlay=$underlay_hash"
        hash_files "$WS/src" "$REPO/config"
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

# colcon cannot turn a copied build into a symlinked one (or back) in place: a tree
# built in the other mode (CI=true's install, then a plain run) is built afresh.
MODE_FILE="$WS/build/.rbfntsm-build-mode"
if [ -f "$MODE_FILE" ] && [ "$(cat "$MODE_FILE")" != "$RBFNTSM_BUILD" ]; then
    log "ros2_ws was built in $(cat "$MODE_FILE") mode: removing ros2_ws/build and install for a $RBFNTSM_BUILD build"
    rm -rf "$WS/build" "$WS/install"
fi

t0=$SECONDS
log "colcon build ($RBFNTSM_BUILD) of ros2_ws ..."
set +e
(
    cd "$WS"
    clean_ros_env
    # The underlay: control_msgs' prefix on AMENT_PREFIX_PATH, CMAKE_PREFIX_PATH,
    # PYTHONPATH, ... and on COLCON_PREFIX_PATH (so ros2_ws/install/setup.bash
    # chains it too).
    if [ "$underlay_hash" != none ]; then
        case $- in *u*) set +u; . "$UNDERLAY/local_setup.bash"; set -u ;; *) . "$UNDERLAY/local_setup.bash" ;; esac
    fi
    venv_prefix_last
    colcon_build "${COLCON_MODE[@]}" "${CMAKE_ARGS[@]}"
)
rc=$?
set -e
if [ "$rc" -ne 0 ]; then
    echo "[setup] colcon build failed (exit $rc); full logs in $WS/log/latest_build" >&2
    exit "$rc"
fi
echo "$src_hash" > "$BUILD_STAMP"
echo "$RBFNTSM_BUILD" > "$MODE_FILE"
log "colcon build done in $((SECONDS - t0)) s; set-up took $((SECONDS - t_start)) s"
