#!/usr/bin/env bash
# Re-create the shipped Flatbush STGP checkpoint from scratch: simulate the days, train, evaluate.
#   ./ttcx run bash scripts/make_model.sh [DAYS] [SEED]
# Writes ros_ws/src/ttcx_predictor/models/flatbush_stgp.pt and runs/eval/ (eval.md, .csv, .png).
# Resumable: days already simulated in data/flatbush are kept.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
DAYS=${1:-20}
SEED=${2:-0}
python -m ttcx_sim_bridge.dataset --out data/flatbush --days "$DAYS" --workers 2 --seed "$SEED"
python -m ttcx_predictor.train --data data/flatbush \
  --out ros_ws/src/ttcx_predictor/models/flatbush_stgp.pt --seed "$SEED" --epochs 30 --patience 5
python -m ttcx_predictor.evaluate --data data/flatbush \
  --model ros_ws/src/ttcx_predictor/models/flatbush_stgp.pt --out runs/eval --seed "$SEED"
