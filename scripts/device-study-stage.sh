# On the GPU machine (shared/device/README.md), after the wheel bundles are staged: one learner's
# runs of one stage of study=paper_short (the seeds packed on the card), brought back as slim exports.
# The source travels as a git archive of a fixed commit, so the call does not depend on what
# else is in the working tree:  git archive HEAD > gpu_stage/head.tar  (gpu_stage/ is carried).
# usage: ARM=sac_amp STUDY_ARGS=study.runs_per_gpu=4 bash scripts/device-study-stage.sh   (an H100 holds
# four AMP+SAC runs), then ARM=ppo_amp in a second call.
# The wave stage warm-starts from the flat runs: STAGE=wave SEED_STUDY=gpu_stage/flat.tgz (a tarball of
# an earlier call's slim flat export, which holds each run's policy) puts them into the study folder
# first; ONLY narrows the runs (default: all of the arm's runs of the stage), e.g.
#   STAGE=wave ONLY='wave/sac_amp/seed=[0-3]' SEED_STUDY=gpu_stage/flat.tgz ARM=sac_amp ...
set -o pipefail
STAGE=${STAGE:-flat}
ROOT=$PWD
mkdir -p /tmp/src && tar -xf gpu_stage/head.tar -C /tmp/src && cd /tmp/src
if [ -n "${SEED_STUDY:-}" ] && [ ! -e runs/studies/paper_short/study.yaml ]; then
  mkdir -p /tmp/seed runs/studies && tar -xzf "$ROOT/$SEED_STUDY" -C /tmp/seed \
    && cp -r /tmp/seed/*/ runs/studies/paper_short && echo "seeded the study folder from $SEED_STUDY"
fi
source scripts/device-env.sh
nvidia-smi --query-gpu=name,memory.used,memory.total --format=csv > "$OUT/smi_before_$ARM.txt"
# GPU use and memory every 20 s: the packing figures (k = 5 runs on one card)
( while sleep 20; do nvidia-smi --query-gpu=utilization.gpu,memory.used --format=csv,noheader; done ) \
  > "$OUT/smi_$ARM.txt" 2>&1 &
timeout "${STUDY_S:-555}" python3 -m ampbench.commands.cli study study=paper_short --only "${ONLY:-$STAGE/$ARM/*}" --no-report ${STUDY_ARGS:-} \
  > "$OUT/study_$ARM.log" 2>&1
echo "study rc=$?"
kill %1 2>/dev/null
python3 -m ampbench.commands.cli study status runs/studies/paper_short > "$OUT/status_$ARM.txt" 2>&1
python3 -m ampbench.commands.cli export "runs/studies/paper_short/$STAGE/$ARM" --slim "/tmp/export_$ARM" > "$OUT/export_$ARM.log" 2>&1
echo "export rc=$?"; du -sh "/tmp/export_$ARM"
# files come back at most two folders down and 16 MiB each: one tarball in 15 MB parts
# (here: cat export_$ARM.tgz.part_* | tar -xz)
tar -czf "/tmp/export_$ARM.tgz" -C /tmp "export_$ARM" && split -b 15M "/tmp/export_$ARM.tgz" "$OUT/export_$ARM.tgz.part_"
tail -n 15 "$OUT/study_$ARM.log"
