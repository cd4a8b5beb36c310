#!/usr/bin/env bash
# Run the csad-dp tests: sets up if needed, isolates ROS (unique ROS_DOMAIN_ID, localhost
# discovery), type-checks message fields, passes extra arguments to pytest.
#
#   scripts/test.sh                      everything (what CI runs: .ci/run)
#   scripts/test.sh -m "not system"      the inner loop: core and in-process ROS tests
#   scripts/test.sh -m core              no rclpy at all
#   scripts/test.sh tests/model -q -x    one directory (or file, or file::test)
#
# Kinds (pytest.ini): core (no rclpy), ros (in-process rclpy), system (DDS processes, ros2 run,
# network namespaces, whole runs); slow marks the long ones of any kind.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
CSAD_SETUP_QUIET=${CSAD_SETUP_QUIET:-1} bash scripts/setup.sh
set +u
# shellcheck disable=SC1091
source "$ROOT/.csad_env.sh"
set -u
export ROS_PYTHON_CHECK_FIELDS=1
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# A domain id of our own unless the caller chose one: tests/conftest.py locks a free one of
# 1..69 for the run (run_4corner.sh takes 70..100, whose Fast DDS ports stay below the ephemeral
# range, scripts/run_helpers.py).
# localhost discovery is not isolation: bind DDS to the loopback interface (config/fastdds)
export FASTRTPS_DEFAULT_PROFILES_FILE=${FASTRTPS_DEFAULT_PROFILES_FILE:-$ROOT/config/fastdds/loopback.xml}
export FASTDDS_DEFAULT_PROFILES_FILE=${FASTDDS_DEFAULT_PROFILES_FILE:-$FASTRTPS_DEFAULT_PROFILES_FILE}
export PYTHONDONTWRITEBYTECODE=1
echo "[test] ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-(a free one, locked by tests/conftest.py)}, discovery LOCALHOST (loopback only), ROS_PYTHON_CHECK_FIELDS=1"
exec python -m pytest "$@"
