#!/usr/bin/env bash
# Run the whole csad-dp test suite: sets up if needed, isolates ROS (unique ROS_DOMAIN_ID,
# localhost discovery), type-checks message fields, passes extra arguments to pytest.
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
# A domain id of our own (1..100) unless the caller chose one.
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}
export PYTHONDONTWRITEBYTECODE=1
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID, discovery LOCALHOST, ROS_PYTHON_CHECK_FIELDS=1"
exec python -m pytest "$@"
