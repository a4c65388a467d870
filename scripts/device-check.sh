# On the GPU machine, after the wheel bundles are staged (shared/device/README.md): the checks
# that only run on CUDA, then the throughput benchmarks of docs/results.md, before a study stage.
# Source: a git archive of a fixed commit, as in device-study-stage.sh (gpu_stage/head.tar).
# usage: bash scripts/device-check.sh   (results under $OUT: pytest log, bench JSON)
set -o pipefail
mkdir -p /tmp/src && tar -xf gpu_stage/head.tar -C /tmp/src && cd /tmp/src
source scripts/device-env.sh
# every test whose name says CUDA (graph capture, no host syncs, parity with MuJoCo C, TF32/bf16)
timeout "${TEST_S:-200}" python3 -m pytest -q -rs -p no:cacheprovider -k cuda \
  tests/envs tests/algorithms tests/platform > "$OUT/pytest_cuda.log" 2>&1
echo "pytest rc=$?"; tail -n 5 "$OUT/pytest_cuda.log"
ab 120 bench_env bench env --num-envs 4096 --terrain flat --steps 50
ab 90 bench_sac bench train algo=sac_amp --seconds 10
ab 90 bench_ppo bench train algo=ppo_amp --seconds 10
