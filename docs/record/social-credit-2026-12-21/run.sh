#!/usr/bin/env bash
# Issue 15 experiment: --ego-reward expected (departed cars get beta*gamma*V0 of the ego's critic).
# usage (from the repository root, the release binary built): docs/record/social-credit-2026-12-21/run.sh SEED [present|expected]
set -euo pipefail
seed=$1; credit=${2:-expected}  # as run: seeds 60, 61, 62, each with present and expected
TJP=${TJP:-target/release/tjunction-policies}
out=${OUT:-runs/social-credit}; ck=$out/ck-$credit-$seed; rep=$out/rep-$credit-$seed
mkdir -p $ck $rep
cp -n policies/checkpoints/*.json policies/checkpoints/*.safetensors $ck/ 2>/dev/null || true
echo "== $(date -u +%T) guides seed $seed credit $credit"
$TJP train-social-guides --samples 3000000 --ego-reward $credit --seed $seed --name social_guides --checkpoints $ck --reports $rep --quiet --fresh
echo "== $(date -u +%T) meta"
$TJP train-social-meta --samples 3000000 --ego-reward $credit --seed $seed --name social_meta --guides social_guides --checkpoints $ck --reports $rep --quiet --fresh
echo "== $(date -u +%T) dial"
$TJP dial --policies guides,meta --egos liu2022 --episodes 300 --checkpoints $ck --reports $rep
echo "== $(date -u +%T) done"
