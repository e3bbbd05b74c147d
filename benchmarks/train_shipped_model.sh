#!/usr/bin/env bash
# Reproduces brdfz's own earlier model, brdfz-np7 (no longer shipped; written to runs/np7-model):
# corpus -> training -> export -> hyperNet.
# Needs ../shared (reference model, RGL files) and the train extra. About 110 minutes on 2 cores
# (tables ~15, training ~90, hyperNet ~3).
set -euo pipefail
cd "$(dirname "$0")/.."
SHARED=${BRDFZ_SHARED:-../shared}
CACHE=.cache/brdfz
export BRDFZ_REFERENCE=$SHARED/data/npbrdf/npbrdf_reference.npz

# 1. Training tables. The first 39 training materials were materialized in full; to fit the CPU
#    budget the other 75 were materialized with a random 25% of their bins (the rest missing, as
#    unmeasured MERL entries are): the same sampling distribution at a quarter of the cost.
names=$(python -c "
from brdfz.corpus.reference import ReferenceModel; from brdfz.corpus.split import training_reference_names
print(' '.join(training_reference_names(ReferenceModel().names)))")
set -- $names
brdfz corpus materialize -q "${@:1:39}" -o $CACHE/reference
brdfz corpus materialize -q "${@:40}" -o $CACHE/reference-f0.25 --fraction 0.25
brdfz corpus materialize -q white-diffuse-bball green-acrylic nickel blue-fabric -o $CACHE/val-f0.25 --fraction 0.25

# 2. The training set: reference tables of the training split + the 19 real RGL measurements.
rm -rf $CACHE/train-set && mkdir -p $CACHE/train-set
for n in "$@"; do
  f=$CACHE/reference/$n.binary; [ -f "$f" ] || f=$CACHE/reference-f0.25/$n.binary
  ln -s "$(realpath "$f")" $CACHE/train-set/
done
ln -s "$(realpath "$SHARED"/data/rgl)"/*.bsdf $CACHE/train-set/

# 3. Train (bf16 autocast on the CPU) in two stages, export to ONNX. Stage 1 is the v1 model of
#    2026-12-14 (7,000 steps, 35 min); stage 2 goes on from its exported weights with a fresh
#    optimizer and a second cosine schedule (2026-12-15, 53 min).
brdfz train $CACHE/train-set --exclude-held-out --val $CACHE/val-f0.25 -o runs/np7 \
  --steps "${STEPS:-7000}" --batch 16 --targets 2048 --lr 5e-4 --dec-width 256 --dec-depth 6 \
  --seed 0 --precision bf16 --log-every 50 --val-every 500 --ckpt-every 250 ${RESUME:+--resume}
brdfz export-model runs/np7/checkpoint.pt -o runs/np7-v1 --name brdfz-np7-v1 -f
brdfz train $CACHE/train-set --exclude-held-out --val $CACHE/val-f0.25 -o runs/np7-stage2 \
  --init-from runs/np7-v1 --steps "${STEPS2:-10000}" --batch 16 --targets 2048 --lr 2.5e-4 \
  --seed 1 --precision bf16 --log-every 50 --val-every 500 --ckpt-every 250 ${RESUME2:+--resume}
brdfz export-model runs/np7-stage2/checkpoint.pt -o runs/np7-model --name brdfz-np7-v2 -f

# 4. The hyperNet (mainnet mode), distilled from the stage-2 decoder; the int8 decoder.
brdfz train-hypernet runs/np7-stage2/checkpoint.pt $CACHE/train-set --model-dir runs/np7-model \
  --steps "${HYPER_STEPS:-5000}" --exclude-held-out
python -c "from brdfz.model.export import quantize_decoder; quantize_decoder('runs/np7-model')"
