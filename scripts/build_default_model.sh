#!/usr/bin/env bash
# Rebuild the shipped default model from nothing, with the documented commands.
#
#   WORK=work/ship REALMAPS=../shared/realmaps bash scripts/build_default_model.sh
#
# Deterministic (seeds below) and resumable: rerun after an interruption and finished steps are
# skipped or resumed. Measured here on 2 cores shared with other jobs: generated data 51 min,
# real data 20 min, the two extra set-ups 17 min, training 32 min (2 threads, 14 epochs of about
# 78 s, plus preparing the images and the map-v2 statistics). Again on 2 cores on 2026-12-24
# (twelfth session, FRONT=front-180-footprint, steps 1-4): generated data 2 min, real data 1 min,
# the two extra set-ups 7 min, training 38 min (27 of them preparing the images and statistics on
# one core, then 14 epochs of about 45 s).
# Fifteenth session (2026-12-24): the SLAM training floors are imported with --slam-void unseen
# (the simulator's beams end at a SLAM map's unknown, so their runs look like the SLAM maps instead
# of white boxes; the plans' runs are bit-identical): the shipped model `fpv`
# (docs/model-choices.md, "The SLAM floors as their robot mapped them"). SLAM_VOID=outside
# rebuilds the model before it (`fp`; not copied into the package unless SHIP=yes).
# The previous defaults: generated + real data, one set-up (2026-12-23) is this script at commit
# 8087f6d; generated buildings only, plain resize rule, at commit 6e602bd.
set -euo pipefail
WORK=${WORK:-work/ship}
REALMAPS=${REALMAPS:-../shared/realmaps}
SEED=${SEED:-2026}
CONFIG=${CONFIG:-configs/default.yaml}
# The front-laser set-up of step 3b. The shipped model (`fp`, shipped in the thirteenth session):
# front-180-footprint, the 180 degree front laser that knows its footprint at the start
# (docs/model-choices.md, "The front laser corrected in training"). FRONT=front-180 rebuilds the
# model shipped before it (whose robot cannot leave its start on some floors); it is not copied
# into the package unless SHIP=yes.
FRONT=${FRONT:-front-180-footprint}
SLAM_VOID=${SLAM_VOID:-unseen}
mkdir -p "$WORK"

# 1. Generated buildings: 45 medium, 30 small, and 3 of 12 large (the other large ones take
#    10-60 min per run on 2 cores).
if [ ! -f "$WORK/envs/.done" ]; then
  mapcomplete envs generate --count 45 --seed 2026 --size medium --out "$WORK/envs-all"
  mapcomplete envs generate --count 30 --seed 2027 --size small --out "$WORK/envs-all"
  mapcomplete envs generate --count 12 --seed 2028 --size large --out "$WORK/envs-all"
  mkdir -p "$WORK/envs"
  for f in "$WORK"/envs-all/*.yaml; do
    n=$(basename "$f" .yaml)
    case $n in env_2028_000[3-9]|env_2028_001[01]) continue ;; esac
    cp "$WORK/envs-all/$n".{yaml,pgm,json} "$WORK/envs/"
  done
  touch "$WORK/envs/.done"
fi

# 2. Real training buildings of configs/realmaps-split.yaml (read from $REALMAPS, never copied
#    into the repository). The Infinite Corridor SLAM map is left out: its speckled map keeps the
#    baseline from firing, so a run goes on to the 6 h budget (one worker held > 4.5 GB).
if [ ! -f "$WORK/envs-real/.done" ]; then
  mapcomplete envs import --realmaps "$REALMAPS" --split train --slam-void "$SLAM_VOID" --out "$WORK/envs-real"
  rm -f "$WORK"/envs-real/infinite-corridor.*
  touch "$WORK/envs-real/.done"
fi

# 3. Training data: a snapshot every 120 s (denser than the batch protocol's 600 s), the default
#    simulator (version 3), then one merged set (environments renamed gen.* / real.*).
mapcomplete dataset build --envs "$WORK/envs" --runs-per-env 4 --snapshot-every 120 --workers 2 \
  --seed "$SEED" --out "$WORK/data-gen"
mapcomplete dataset build --envs "$WORK/envs-real" --runs-per-env 2 --snapshot-every 120 --workers 2 \
  --seed "$SEED" --out "$WORK/data-real"
# 3b. The real training floors explored by two more robot set-ups of `realbench --list-setups`
#     ($FRONT: a 180 degree field of view; coarse-utility: 0.1 m cells and the utility
#     strategy); docs/model-choices.md "More robot set-ups in the training data".
mapcomplete dataset real --realmaps "$REALMAPS" --split train --exclude infinite-corridor \
  --setups "$FRONT",coarse-utility --runs-per-env 2 --snapshot-every 120 --seed "$SEED" --workers 2 \
  --slam-void "$SLAM_VOID" --out "$WORK/real-setups"
# One merged set; the generated maps go in twice (double weight: the rule-passing candidate
# 'setups2-gen2'; environments renamed gen.* / gen2.* / real.* / r-$FRONT.* / r-coarse-utility.*).
[ -f "$WORK/data-mix/metadata.json" ] || \
  mapcomplete dataset merge "$WORK/data-gen" "$WORK/data-gen" "$WORK/data-real" \
    "$WORK/real-setups/data/$FRONT" "$WORK/real-setups/data/coarse-utility" \
    --tags gen gen2 real "r-$FRONT" r-coarse-utility --out "$WORK/data-mix"

# 4. Train and export.
if [ ! -f "$WORK/model/model.pt" ]; then
  if [ -f "$WORK/model/last.pt" ]; then resume=--resume; else resume=; fi
  mapcomplete train --config "$CONFIG" --data "$WORK/data-mix" --out "$WORK/model" $resume
fi
mapcomplete export "$WORK/model" --out "$WORK/model/model.onnx"

# 5. Judge it on real buildings (validation split for choices, test split once) and on the
#    generated test split; see docs/model-choices.md "Real buildings" for the figures. The calibration is
#    fitted on the real validation maps of the three set-ups (merged into one data set).
mapcomplete realbench --realmaps "$REALMAPS" --split val,test --setups reference,coarse-utility,"$FRONT" \
  --slam-void "$SLAM_VOID" --model "$WORK/model" --out "$WORK/realbench"
[ -f "$WORK/realval/metadata.json" ] || mapcomplete dataset merge "$WORK"/realbench/data/{reference,coarse-utility,"$FRONT"} \
  --out "$WORK/realval"
# folds by building (the floors of one building are alike: folds by floor flatter a fit)
mapcomplete calibrate --model "$WORK/model" --data "$WORK/realval" --split val --split-file configs/realmaps-split.yaml
python benchmarks/bench_criteria.py --data "$WORK"/realbench/data/{reference,coarse-utility,"$FRONT"} \
  --model "$WORK/model" --select-split val --report-split test --out "$WORK/criteria.json"
python benchmarks/bench_model_choice.py --split test --protocol batch --data "$WORK/data-gen" \
  --model new="$WORK/model" > "$WORK/generated_test.json"

# 6. Ship: copy the model into the package (a candidate of another FRONT only with SHIP=yes).
if [ "$FRONT" = front-180-footprint ] && [ "$SLAM_VOID" = unseen ]; then SHIP=${SHIP:-yes}; else SHIP=${SHIP:-no}; fi
if [ "$SHIP" != yes ]; then
  echo "candidate left in $WORK/model (SHIP=yes copies it into the package)"
  exit 0
fi
DEST=src/mapcomplete/data/model
mkdir -p "$DEST"
cp "$WORK/model/model.onnx" "$WORK/model/model.pt" "$WORK/model/config.yaml" "$WORK/model/metrics.json" \
  "$WORK/model/calibration.json" "$WORK/model/calibration_reliability.png" "$DEST/"
echo "shipped to $DEST"
