#!/usr/bin/env bash
# Issue 15 probe: the A2C drivers of beta = 2 and 3 with the anti-stall term at SAMPLES agent-samples each (fresh runs, the default seed), then the dial with the baseline ego at those beta (300 episodes, the evaluation seeds).
set -euo pipefail
S=$1
TJP=${TJP:-target/release/tjunction-policies}
out=${OUT:-runs/social-a2c}; ck=$out/ck-$S; rep=$out/rep-$S
mkdir -p $ck $rep
cp -n policies/checkpoints/ego_liu2022.{json,safetensors} $ck/
echo "== $(date -u +%T) a2c $S"
$TJP train-social-a2c --betas 2,3 --samples $S --anti-stall --checkpoints $ck --reports $rep --quiet --fresh
echo "== $(date -u +%T) dial"
$TJP dial --policies a2c --egos liu2022 --betas 2,3 --episodes 300 --checkpoints $ck --reports $rep
echo "== $(date -u +%T) done"
