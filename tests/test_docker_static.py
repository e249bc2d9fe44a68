"""docker/ checked statically (there is no container engine here, see docker/README.md):
every dependency key of the package.xml files in ros2_ws/src is one the image resolves
(control_msgs the real ros-jazzy-control-msgs, never the vendored copy), the
Dockerfile installs them with rosdep from the package.xml files, builds with colcon,
runs as a non-root user and starts the demo with `ros2 run`; the entry point is valid
bash; the executables the README, docs/ and docker/README.md name exist in the
colcon install."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import xml.etree.ElementTree as ET

import pytest
import yaml

from paths import REPO

DOCKER = REPO / "docker"
DOCKERFILE = DOCKER / "Dockerfile"
PACKAGES = ("rbfntsm_controller", "arm_sim", "rbfntsm_msgs")

ROSDEP_KEYS = {
    # key -> what rosdep installs for it on Ubuntu 24.04 with ROS 2 Jazzy.
    # ROS packages (rosdistro jazzy/distribution.yaml): ros-jazzy-<name, _ -> ->
    "rclpy": "ros-jazzy-rclpy",
    "sensor_msgs": "ros-jazzy-sensor-msgs",
    "std_msgs": "ros-jazzy-std-msgs",
    "trajectory_msgs": "ros-jazzy-trajectory-msgs",
    "rosgraph_msgs": "ros-jazzy-rosgraph-msgs",
    "builtin_interfaces": "ros-jazzy-builtin-interfaces",
    "diagnostic_msgs": "ros-jazzy-diagnostic-msgs",  # ros2/common_interfaces
    "lifecycle_msgs": "ros-jazzy-lifecycle-msgs",  # ros2/rcl_interfaces
    # control_msgs: released for Jazzy (rosdistro jazzy/distribution.yaml, from
    # ros-controls/control_msgs branch jazzy); interfaces/control_msgs is the pip
    # set-up's copy of a subset of it
    "control_msgs": "ros-jazzy-control-msgs",
    # an interface package's build tools and runtime (rosidl_defaults, ament_cmake)
    "ament_cmake": "ros-jazzy-ament-cmake",
    "rosidl_default_generators": "ros-jazzy-rosidl-default-generators",
    "rosidl_default_runtime": "ros-jazzy-rosidl-default-runtime",
    "pinocchio": "ros-jazzy-pinocchio",
    "example-robot-data": "ros-jazzy-example-robot-data",
    # system keys (rosdistro rosdep/python.yaml, ubuntu: entries)
    "python3-dev": "python3-dev",
    "python3-numpy": "python3-numpy",
    "python3-yaml": "python3-yaml",
    "python3-matplotlib": "python3-matplotlib",
    "python3-pytest": "python3-pytest",
    # not in rosdistro: docker/rosdep.yaml (a local rosdep source), pip
    "python3-rosbags-pip": "pip: rosbags",
}
WORKSPACE_PACKAGES = set(PACKAGES)  # satisfied by the sources (rosdep --ignore-src)
DEPENDENCY_TAGS = ("depend", "exec_depend", "build_depend", "build_export_depend",
                   "test_depend", "buildtool_depend")


def dockerfile_instructions() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) of the Dockerfile, continuation lines joined."""
    text = re.sub(r"\\\n", " ", DOCKERFILE.read_text())
    instructions = []
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        keyword, _, rest = line.partition(" ")
        instructions.append((keyword.upper(), rest.strip()))
    return instructions


def instruction_args(keyword: str) -> list[str]:
    return [rest for key, rest in dockerfile_instructions() if key == keyword]


@pytest.mark.parametrize("package", PACKAGES)
def test_every_dependency_key_is_one_the_image_resolves(package):
    root = ET.parse(REPO / "ros2_ws" / "src" / package / "package.xml").getroot()
    keys = [element.text.strip() for tag in DEPENDENCY_TAGS for element in root.iter(tag)]
    assert keys, f"{package}/package.xml declares no dependencies"
    unknown = [key for key in keys if key not in ROSDEP_KEYS and key not in WORKSPACE_PACKAGES]
    assert not unknown, (f"{package}/package.xml keys without a known rosdep resolution: "
                         f"{unknown}; add them to ROSDEP_KEYS after checking rosdistro")


def test_every_package_in_the_workspace_is_checked():
    found = {path.parent.name for path in (REPO / "ros2_ws" / "src").glob("*/package.xml")}
    assert found == set(PACKAGES)


def test_the_image_takes_control_msgs_from_rosdep_not_the_vendored_copy():
    """interfaces/control_msgs is for the pip set-up: the image neither copies nor builds
    it; the controller's <depend>control_msgs</depend> makes rosdep install the real one."""
    root = ET.parse(REPO / "ros2_ws" / "src" / "rbfntsm_controller" / "package.xml").getroot()
    assert "control_msgs" in [element.text.strip() for element in root.iter("depend")]
    assert ROSDEP_KEYS["control_msgs"] == "ros-jazzy-control-msgs"
    assert (REPO / "interfaces" / "control_msgs" / "package.xml").is_file()
    for instruction in ("COPY", "ADD", "RUN"):
        for args in instruction_args(instruction):
            assert "interfaces" not in args, f"{instruction} {args}"
    ignored = (DOCKER / "Dockerfile.dockerignore").read_text().split()
    assert "interfaces" in ignored


def test_the_local_rosdep_source_defines_the_keys_rosdistro_lacks():
    local = yaml.safe_load((DOCKER / "rosdep.yaml").read_text())
    pip_keys = {key for key, value in ROSDEP_KEYS.items() if value.startswith("pip:")}
    assert pip_keys <= set(local)
    for key in pip_keys:
        assert local[key]["ubuntu"]["pip"]["packages"] == [ROSDEP_KEYS[key].split(": ")[1]]
    run = " ".join(instruction_args("RUN"))
    assert "/etc/ros/rosdep/sources.list.d/" in run and "rbfntsm.yaml" in run
    assert any("docker/rosdep.yaml" in copy for copy in instruction_args("COPY"))


def test_the_image_installs_dependencies_with_rosdep_from_the_package_xml_files():
    run = " ".join(instruction_args("RUN"))
    assert re.search(r"rosdep install\b[^&]*--from-paths\s+\S*ros2_ws/src", run), run
    assert "--ignore-src" in run and "rosdep update" in run
    # the sources are in the image before rosdep reads them
    assert any("ros2_ws/src" in copy for copy in instruction_args("COPY"))


def test_rosbags_is_pinned_to_the_requirements_version():
    pinned = [line for line in (REPO / "requirements.txt").read_text().splitlines()
              if line.startswith("rosbags==")]
    assert len(pinned) == 1
    run = " ".join(instruction_args("RUN"))
    # either the literal pin or a grep of requirements.txt's line
    assert pinned[0] in run or ("^rosbags==" in run and "requirements.txt" in run)
    assert "--break-system-packages" in run


def test_the_base_image_is_the_official_jazzy_one():
    (base,) = instruction_args("FROM")
    assert base.split()[0] in ("ros:jazzy", "ros:jazzy-ros-base", "osrf/ros:jazzy-desktop")


def test_it_builds_with_colcon_and_runs_as_a_non_root_user():
    run = " ".join(instruction_args("RUN"))
    assert "colcon build" in run
    users = instruction_args("USER")
    assert users, "no USER: the container would run as root"
    user = users[-1].split(":")[0]
    if user.startswith("${"):
        name = user.strip("${}")
        (default,) = [arg.split("=", 1)[1] for arg in instruction_args("ARG")
                      if arg.startswith(f"{name}=")]
        user = default
    assert user not in ("root", "0")
    assert "useradd" in run


def test_the_default_command_runs_the_closed_loop_demo_with_ros2_run():
    (cmd,) = instruction_args("CMD")[-1:]
    argv = yaml.safe_load(cmd) if cmd.startswith("[") else shlex.split(cmd)
    assert argv[:4] == ["ros2", "run", "arm_sim", "rbfntsm-run"]
    config = argv[argv.index("--config") + 1]
    assert (REPO / config).is_file()
    (entrypoint,) = instruction_args("ENTRYPOINT")
    assert "entrypoint.sh" in entrypoint


def test_the_entrypoint_is_valid_bash_and_sources_ros_and_the_workspace():
    script = DOCKER / "entrypoint.sh"
    result = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    text = script.read_text()
    assert "/opt/ros/" in text and "setup.bash" in text
    assert "ros2_ws/install/setup.bash" in text
    assert 'exec "$@"' in text
    if shutil.which("shellcheck"):
        lint = subprocess.run(["shellcheck", str(script)], capture_output=True, text=True)
        assert lint.returncode == 0, lint.stdout


def test_the_build_context_leaves_local_builds_out():
    ignored = (DOCKER / "Dockerfile.dockerignore").read_text().split()
    for path in (".venv", "ros2_ws/build", "ros2_ws/install", "ros2_ws/log", "results"):
        assert path in ignored


DOCUMENTS = [REPO / "README.md", DOCKER / "README.md", *sorted((REPO / "docs").glob("*.md"))]
"""Where the documentation names executables (the `ros2 run` table is in docs/nodes.md)."""


def readme_executables() -> list[tuple[str, str]]:
    """Every (package, executable) the README, docs/*.md or docker/README.md names as
    `ros2 run <pkg> <exe>`."""
    text = "\n".join(path.read_text() for path in DOCUMENTS)
    found = re.findall(r"ros2 run (?:--\S+ )*([a-z_]+) ([A-Za-z0-9_.-]+)", text)
    return sorted({(pkg, exe) for pkg, exe in found if pkg in PACKAGES})


@pytest.mark.parametrize("package, executable", readme_executables())
def test_the_executables_the_readme_names_exist_in_the_colcon_install(package, executable):
    path = REPO / "ros2_ws" / "install" / package / "lib" / package / executable
    assert path.is_file(), f"{path} missing: is it an entry point in {package}/setup.py?"
