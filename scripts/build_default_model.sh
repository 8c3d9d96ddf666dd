#!/usr/bin/env bash
# Rebuild the shipped default model from nothing, with the documented commands.
#
#   WORK=work/ship bash scripts/build_default_model.sh
#
# Every step is deterministic (seeds below) and resumable: rerun the script after an
# interruption and finished steps are skipped or resumed. About 1 h on 2 CPU cores
# (data set ~45 min, training a few minutes, evaluation data ~15 min).
set -euo pipefail
WORK=${WORK:-work/ship}
SEED=${SEED:-2026}
CONFIG=${CONFIG:-configs/default.yaml}
mkdir -p "$WORK"

# 1. 87 buildings: 45 medium, 30 small, 12 large (> 10,000 m2), every family mixed.
if [ ! -f "$WORK/envs/.done" ]; then
  mapcomplete envs generate --count 45 --seed 2026 --size medium --out "$WORK/envs"
  mapcomplete envs generate --count 30 --seed 2027 --size small --out "$WORK/envs"
  mapcomplete envs generate --count 12 --seed 2028 --size large --out "$WORK/envs"
  touch "$WORK/envs/.done"
fi

# 2. Training data: 4 nearest-frontier runs per building, a snapshot every 120 s (denser than the
#    batch protocol's 600 s, so a 2-core machine gets enough maps near the explored boundary).
mapcomplete dataset build --envs "$WORK/envs" --runs-per-env 4 --snapshot-every 120 --workers 2 \
  --seed "$SEED" --out "$WORK/data-train"

# 3. Train and export.
if [ ! -f "$WORK/model/model.pt" ]; then
  if [ -f "$WORK/model/last.pt" ]; then resume=--resume; else resume=; fi
  mapcomplete train --config "$CONFIG" --data "$WORK/data-train" --out "$WORK/model" $resume
fi
mapcomplete export "$WORK/model" --out "$WORK/model/model.onnx"

# 4. Evaluation data on the test-split buildings only (the same runs: run seeds depend only on
#    the seed, the building and the run index), batch (600 s) and online (30 s) protocols.
python - "$WORK" "$SEED" <<'PY'
import shutil, sys
from pathlib import Path
from mapcomplete.dataset.splits import split_environments
from mapcomplete.envs import list_environments
work, seed = Path(sys.argv[1]), int(sys.argv[2])
names = [p.stem for p in list_environments(work / "envs")]
test = work / "envs-test"
test.mkdir(exist_ok=True)
for name, split in split_environments(names, seed=seed).items():
    if split == "test":
        for ext in ("yaml", "pgm", "json"):
            shutil.copy2(work / "envs" / f"{name}.{ext}", test / f"{name}.{ext}")
PY
mapcomplete dataset build --envs "$WORK/envs-test" --runs-per-env 4 --protocol batch --workers 2 \
  --seed "$SEED" --out "$WORK/data-batch"
mapcomplete dataset build --envs "$WORK/envs-test" --runs-per-env 4 --protocol online --workers 2 \
  --seed "$SEED" --out "$WORK/data-online"

# 5. The reference's tables for every criterion.
mapcomplete evaluate --model "$WORK/model" --data "$WORK/data-batch" --protocol batch --split all \
  --out "$WORK/eval-batch"
mapcomplete evaluate --model "$WORK/model" --data "$WORK/data-online" --protocol online --split all \
  --out "$WORK/eval-online"

# 6. Ship: copy the model into the package.
DEST=src/mapcomplete/data/model
mkdir -p "$DEST"
cp "$WORK/model/model.onnx" "$WORK/model/model.pt" "$WORK/model/config.yaml" "$WORK/model/metrics.json" "$DEST/"
cp "$WORK/eval-batch/metrics.json" "$DEST/eval_batch.json"
cp "$WORK/eval-online/metrics.json" "$DEST/eval_online.json"
echo "shipped to $DEST"
