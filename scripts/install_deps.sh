#!/usr/bin/env bash
# Installs the Debian 12 packages epc needs. Idempotent: does nothing (quickly) when all are present.
set -euo pipefail
packages=(
  build-essential cmake git pkg-config ccache
  libeigen3-dev libboost-dev libyaml-cpp-dev nlohmann-json3-dev libcli11-dev libnlopt-cxx-dev libnanoflann-dev
  googletest libgtest-dev libgmock-dev libbenchmark-dev
  clang-14 libclang-rt-14-dev
  gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm
  python3 python3-matplotlib
  # MPI: `epc reproduce` and `epc explicit-build` under mpirun, and their tests
  libopenmpi-dev openmpi-bin
  pybind11-dev python3-pybind11 python3-numpy python3-pytest python3-mypy
  python3-dev python3-venv python3-setuptools python3-wheel python3-build
)
# ROS 1 (Debian's own build, roscpp 1.15): the nodes under ros/ and their closed-loop test against a
# real roscore (ros-core brings roscore, roslaunch, rosbag and rospy).
ros_packages=(
  ros-core libroscpp-dev librosbag-dev python3-rospy python3-rosbag
  libstd-msgs-dev libgeometry-msgs-dev libnav-msgs-dev libdiagnostic-msgs-dev
  python3-nav-msgs python3-geometry-msgs python3-diagnostic-msgs
  # the controller plug-ins (ros/plugins): pluginlib's ClassLoader and its class_loader
  pluginlib-dev libclass-loader-dev libroslib-dev
  # the database and waypoint services (std_srvs/Trigger)
  libstd-srvs-dev python3-std-srvs
)
packages+=("${ros_packages[@]}")
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "epc: installing missing Debian packages: ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
