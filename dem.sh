#!/usr/bin/env bash
# The two commands of the README; each installs what it needs first.
#   ./dem.sh drum [options]     render the default rotating drum into renders/rotating_drum/
#                               (options: python scenes/rotating_drum.py --help)
#   ./dem.sh test [pytest args] run the test suite (add -m slow for the long physics runs)
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}

vulkan_driver() {
  # lavapipe gives headless GGUI on a CPU; without it the software renderer is used
  ls /usr/share/vulkan/icd.d/lvp_icd.*.json >/dev/null 2>&1 && return
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "dem.sh: installing mesa-vulkan-drivers for headless GGUI" >&2
    DEBIAN_FRONTEND=noninteractive apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mesa-vulkan-drivers >/dev/null
  else
    echo "dem.sh: no Vulkan driver and no root to install mesa-vulkan-drivers: the software renderer will be used" >&2
  fi
}

install() {  # $1: the extra to install with the package
  vulkan_driver
  "$PY" -m pip install -q --disable-pip-version-check -e ".[$1]"
}

case "${1:-}" in
  drum) shift; install render; exec "$PY" scenes/rotating_drum.py "$@" ;;
  test) shift; install test; exec "$PY" -m pytest "$@" ;;
  *) echo "usage: ./dem.sh drum [options] | ./dem.sh test [pytest args]" >&2; exit 2 ;;
esac
