# Local rosdep source for keys rosdistro does not have (registered by docker/Dockerfile
# as /etc/ros/rosdep/sources.list.d/50-rbfntsm.list). rosbags (rosbag2 files without
# rosbag2's C++ stack) is on PyPI only; the image pip-installs the version pinned in
# requirements.txt first, so rosdep finds this key satisfied and installs nothing.
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
