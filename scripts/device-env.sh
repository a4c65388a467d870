# Source on the GPU machine after staging the wheels (shared/device/README.md): installs the
# project next to them without network and sets up the environment for `python3 -m ampbench.commands.cli`.
export PYTHONUNBUFFERED=1 WARP_CACHE_PATH=$PWD/.warp_cache OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
python3 -m pip install -q --no-deps --no-index --no-build-isolation --upgrade --target /tmp/proj . >/dev/null 2>&1 \
  || echo "device-env: project install failed"
export PYTHONPATH=/tmp/proj:/root/site
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
# ab SECONDS NAME ARGS...: `ampbench ARGS` under a time limit; its stdout (bench JSON) in $OUT/NAME.log,
# its stderr (progress, library logs) in /tmp/NAME.err, shown when it fails
ab() {
  local t=$1 name=$2 rc; shift 2
  timeout "$t" python3 -m ampbench.commands.cli "$@" > "$OUT/$name.log" 2> "/tmp/$name.err"; rc=$?
  echo "== $name rc=$rc"; [ $rc = 0 ] || { tail -c 300 "$OUT/$name.log"; tail -c 700 "/tmp/$name.err"; }
}
