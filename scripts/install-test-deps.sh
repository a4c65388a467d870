#!/usr/bin/env bash
# Installs everything the test suite needs: ampbench with its [test] extras (MuJoCo Warp,
# submitit, rerun, optuna-dashboard, tensorboard, pytest) and, where the system allows it
# (root + apt), Debian's headless Chromium for the report's browser test.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install -q -e '.[test]'
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
      || echo "install-test-deps: could not install chromium; the browser test of the report will be skipped" >&2
  else
    echo "install-test-deps: not root or no apt-get; install chromium yourself for the report's browser test" >&2
  fi
fi
