#!/usr/bin/env bash
# Installs everything the test suite needs: ampbench with its [test] extras (MuJoCo Warp,
# submitit, rerun, optuna-dashboard, tensorboard, psycopg2, pytest) and, where the system allows
# it (root + apt), Debian's headless Chromium for the report's browser test and PostgreSQL for
# the sweep test against a real RDB server (tests/sweeps/test_sweep_postgres.py).
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install -q -e '.[test]'

apt_updated=0
# apt_install <package> <what is skipped without it>: installs a Debian package as root, else says how.
apt_install() {
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    if [ "$apt_updated" = 0 ]; then
      apt-get update -qq || true
      apt_updated=1
    fi
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$1" >/dev/null \
      || echo "install-test-deps: could not install $1; $2 will be skipped" >&2
  else
    echo "install-test-deps: not root or no apt-get; install $1 yourself for $2" >&2
  fi
}

if ! command -v chromium >/dev/null 2>&1; then
  apt_install chromium "the report's browser test"
fi
# Debian keeps initdb/pg_ctl under /usr/lib/postgresql/<N>/bin (off PATH); the test looks there too.
if ! { command -v pg_ctl && command -v initdb; } >/dev/null 2>&1 \
   && ! ls /usr/lib/postgresql/*/bin/pg_ctl >/dev/null 2>&1; then
  apt_install postgresql "the sweep test against PostgreSQL"
fi
