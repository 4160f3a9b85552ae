#!/usr/bin/env bash
# The test command of README.md: installs what the tests need on a fresh
# Debian machine (ROS 1 from Debian's packages, a virtual environment with
# the Python dependencies), then runs mypy and pytest.
set -euo pipefail
cd "$(dirname "$0")/.."

ROS_PKGS="build-essential cmake python3-venv python3-pip \
  python3-rospy python3-roslaunch python3-rostopic python3-rosnode python3-rostest \
  libroscpp-dev ros-message-generation catkin \
  ros-std-msgs libstd-msgs-dev python3-std-msgs \
  ros-geometry-msgs libgeometry-msgs-dev python3-geometry-msgs \
  ros-nav-msgs libnav-msgs-dev python3-nav-msgs \
  spin chromium chromium-driver"
# (spin re-verifies strategies; Chromium opens the replay page)

need_apt=0
for tool in catkin_make spin chromium chromedriver; do
  command -v "$tool" >/dev/null 2>&1 || need_apt=1
done
[ -x /usr/bin/python3 ] && /usr/bin/python3 -c 'import rospy, ensurepip' >/dev/null 2>&1 || need_apt=1
if [ "$need_apt" = 1 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "tests/run.sh: installing ROS 1 and build tools from Debian packages"
    apt-get update -qq
    # shellcheck disable=SC2086
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $ROS_PKGS >/dev/null
  else
    echo "tests/run.sh: ROS 1, SPIN or Chromium is missing and apt-get is not usable; their tests will be skipped" >&2
  fi
fi

# Debian's python3 sees rospy; a venv with system site packages keeps both worlds.
PY=python3
if [ -x /usr/bin/python3 ] && /usr/bin/python3 -c 'import ensurepip' >/dev/null 2>&1; then
  PY=/usr/bin/python3
fi
VENV=${MCSYNTH_VENV:-$PWD/.venv-tests}
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv --system-site-packages "$VENV"
fi
# Every version pip installs is pinned (tests/constraints.txt); the package is
# built with the pinned setuptools, not whatever an isolated build would fetch.
CONSTRAINTS=$PWD/tests/constraints.txt
pip_install() {
  local log
  log=$(mktemp)
  if ! "$VENV/bin/python" -m pip --disable-pip-version-check -q install -c "$CONSTRAINTS" "$@" >"$log" 2>&1; then
    grep -v "is ignored: it is neither" "$log" >&2 || true
    rm -f "$log"
    echo "tests/run.sh: pip install $* failed" >&2
    exit 1
  fi
  rm -f "$log"
}
pip_install --upgrade pip setuptools wheel
pip_install --no-build-isolation -e '.[test]'
"$VENV/bin/python" -c 'import mcsynth.cli.main, z3, pysat, lark, dd'  # the install worked

export PATH="$VENV/bin:$PATH"
echo "tests/run.sh: mypy"
"$VENV/bin/python" -m mypy
echo "tests/run.sh: pytest"
"$VENV/bin/python" -m pytest -q "$@"
