#!/usr/bin/env bash
# Rebuild the shipped default model from nothing, with the documented commands.
#
#   WORK=work/ship bash scripts/build_default_model.sh
#
# Every step is deterministic (seeds below) and resumable: rerun the script after an
# interruption and finished steps are skipped or resumed. About 35 min on 2 CPU cores
# (data set ~10 min, training ~11 min, evaluation data ~3 min).
set -euo pipefail
WORK=${WORK:-work/ship}
SEED=${SEED:-2026}
CONFIG=${CONFIG:-configs/default.yaml}
mkdir -p "$WORK"

# 1. 87 buildings: 45 medium, 30 small, 12 large (> 10,000 m2), every family mixed; then keep 3
#    of the large ones (institutional, irregular, house): on 2 cores the other large buildings
#    take 10-60 min per run (the 400+-room offices need > 4 h of simulated time).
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

# 2. Training data: 4 nearest-frontier runs per building, a snapshot every 120 s (denser than the
#    batch protocol's 600 s, so a 2-core machine gets enough maps near the explored boundary),
#    default simulator (version 3). The shipped model was trained on simulator version 1's runs
#    (the idealised explorer): this script at commit f3996b2, which passes
#    --sim-config configs/sim-idealised.yaml, rebuilds those bit for bit.
mapcomplete dataset build --envs "$WORK/envs" --runs-per-env 4 --snapshot-every 120 --workers 2 \
  --seed "$SEED" --out "$WORK/data-train"

# 3. Train and export.
if [ ! -f "$WORK/model/model.pt" ]; then
  if [ -f "$WORK/model/last.pt" ]; then resume=--resume; else resume=; fi
  mapcomplete train --config "$CONFIG" --data "$WORK/data-train" --out "$WORK/model" $resume
fi
mapcomplete export "$WORK/model" --out "$WORK/model/model.onnx"

# 4. Evaluation data on the test-split buildings of the training data set (run seeds depend
#    only on the seed, the building and the run index), 10 runs each, batch (600 s) and online
#    (30 s) protocols, with the default simulator (version 3: unreachable frontiers are tried
#    explore_lite's way, so explore_lite's own stop comes as late as on a robot).
python - "$WORK" <<'PY'
import csv, shutil, sys
from pathlib import Path
work = Path(sys.argv[1])
with open(work / "data-train" / "manifest.csv", newline="") as fh:
    test = sorted({row["env"] for row in csv.DictReader(fh) if row["split"] == "test"})
(work / "envs-test").mkdir(exist_ok=True)
for name in test:
    for ext in ("yaml", "pgm", "json"):
        shutil.copy2(work / "envs" / f"{name}.{ext}", work / "envs-test" / f"{name}.{ext}")
PY
mapcomplete dataset build --envs "$WORK/envs-test" --runs-per-env 10 --protocol batch --idle-snapshots --workers 2 \
  --seed "$SEED" --out "$WORK/data-batch"
mapcomplete dataset build --envs "$WORK/envs-test" --runs-per-env 10 --protocol online --idle-snapshots --workers 2 \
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
python - "$WORK" "$DEST" <<'PY'
import json, sys
from pathlib import Path
from mapcomplete._io import atomic_write_json
work, dest = Path(sys.argv[1]), Path(sys.argv[2])
for proto in ("batch", "online"):
    d = json.loads((work / f"eval-{proto}" / "metrics.json").read_text())
    for c in d["stopping"]["criteria"].values():
        c.pop("runs", None)  # per-run rows stay in the evaluation folder
    d["note"] = "summary of 'mapcomplete evaluate' (per-run rows dropped)"
    atomic_write_json(dest / f"eval_{proto}.json", d)
PY
echo "shipped to $DEST"
