# syntax=docker/dockerfile:1
# rbfntsm on ROS 2 Jazzy (Ubuntu 24.04 Noble), with its closed-loop demo as the default command.
#
#   docker build -f docker/Dockerfile -t rbfntsm:jazzy .        # from the repository root
#   docker run --rm rbfntsm:jazzy                                # the closed-loop demo
#
# Base: the official `ros:jazzy` image (ros-base: rclpy, the message packages, rosdep,
# colcon). Not `osrf/ros:jazzy-desktop`: rbfntsm is headless (matplotlib writes PNGs
# with the Agg backend) and needs neither rviz nor Gazebo, so desktop would add ~2 GB
# for nothing. Dependencies come from the package.xml files through rosdep: pinocchio
# and example-robot-data are ROS packages in Jazzy (ros-jazzy-pinocchio,
# ros-jazzy-example-robot-data), the Python ones Ubuntu's (python3-numpy, ...), and so
# does control_msgs (ros-jazzy-control-msgs, the real package): the vendored subset in
# interfaces/ is for the pip set-up only and is neither copied into the image nor built
# (Dockerfile.dockerignore leaves interfaces/ out of the context). rbfntsm_msgs, the
# project's own interface package, is in ros2_ws/src and built with the workspace.
# Not built or run on the machine it was written on (no container engine there):
# see docker/README.md.
FROM ros:jazzy

ARG USERNAME=rbfntsm
ARG USER_UID=1000
ENV ROS_DISTRO=jazzy \
    DEBIAN_FRONTEND=noninteractive \
    PYTHONUNBUFFERED=1 \
    MPLBACKEND=Agg \
    RBFNTSM_HOME=/home/rbfntsm/rbfntsm

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# Build tools (present in ros:jazzy already; listed so the image says what it needs):
# a C/C++ compiler for rbfntsm_msgs' generated type support (rosdep brings cmake,
# ament_cmake and the rosidl generators from its package.xml) and, with the Python
# headers, for rbfntsm_controller's laws/_libm.c.
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        build-essential python3-colcon-common-extensions python3-dev python3-pip \
        python3-rosdep \
    && rm -rf /var/lib/apt/lists/*

# The sources. Only what the build and the demo need (docker/Dockerfile.dockerignore
# keeps .venv, ros2_ws/build|install|log and results/ out of the context).
COPY requirements.txt ${RBFNTSM_HOME}/requirements.txt
COPY ros2_ws/src ${RBFNTSM_HOME}/ros2_ws/src
COPY config ${RBFNTSM_HOME}/config
COPY docker/rosdep.yaml /etc/ros/rosdep/rbfntsm.yaml

# rosbags is not in Ubuntu or the ROS apt repository: pip, pinned to requirements.txt's
# version. Into the system Python with --break-system-packages, not a venv: colcon, the
# installed executables and `ros2 run` use /usr/bin/python3 with the apt-installed
# rclpy and pinocchio, which a venv would hide (and a --system-site-packages venv
# would only add a second interpreter to activate everywhere). pip writes to
# /usr/local/lib/python3.12/dist-packages and leaves apt's files alone; it is the only
# pip package. Installed before rosdep so that rosdep finds its key satisfied.
RUN pip3 install --no-cache-dir --break-system-packages \
        "$(grep -E '^rosbags==' ${RBFNTSM_HOME}/requirements.txt)"

# Every <depend>/<exec_depend>/<buildtool_depend>/<test_depend> key of the package.xml
# files in ros2_ws/src, resolved by rosdep: the ROS and Ubuntu keys from rosdistro
# (control_msgs -> ros-jazzy-control-msgs; rbfntsm_msgs is a source package, skipped by
# --ignore-src), python3-rosbags-pip (not in rosdistro) from docker/rosdep.yaml,
# registered as a local rosdep source.
RUN { [ -f /etc/ros/rosdep/sources.list.d/20-default.list ] || rosdep init; } \
    && echo "yaml file:///etc/ros/rosdep/rbfntsm.yaml" \
        > /etc/ros/rosdep/sources.list.d/50-rbfntsm.list \
    && apt-get update \
    && rosdep update --rosdistro "${ROS_DISTRO}" \
    && PIP_BREAK_SYSTEM_PACKAGES=1 rosdep install --from-paths ${RBFNTSM_HOME}/ros2_ws/src \
        --ignore-src --rosdistro "${ROS_DISTRO}" -y \
    && rm -rf /var/lib/apt/lists/*

# A non-root user owns the workspace and runs everything (Noble's images come with a
# user `ubuntu` at uid 1000: removed, so that ours gets the usual host uid).
RUN (userdel --remove ubuntu 2>/dev/null || true) \
    && useradd --create-home --uid "${USER_UID}" --shell /bin/bash "${USERNAME}" \
    && chown -R "${USERNAME}:${USERNAME}" /home/${USERNAME}

COPY --chmod=0755 docker/entrypoint.sh /entrypoint.sh

USER ${USERNAME}
WORKDIR ${RBFNTSM_HOME}

# Plain (copying) colcon build: the image carries no link back to the sources. colcon
# orders it: rbfntsm_msgs first (rbfntsm_controller depends on it), on top of
# /opt/ros/jazzy, which has control_msgs.
RUN source /opt/ros/${ROS_DISTRO}/setup.bash \
    && cd ros2_ws \
    && colcon build --event-handlers console_direct- console_stderr+ \
    && rm -rf build log

ENTRYPOINT ["/entrypoint.sh"]
# The closed-loop demo: plant, controller, reference and recorder as ROS 2 processes
# (lockstep), the paper's experiment with the stable default; results in ./results.
CMD ["ros2", "run", "arm_sim", "rbfntsm-run", "--config", "config/paper_2dof_stable.yaml"]
