#!/usr/bin/env bash
# Issue 15 probe: [K]'s anti-stall term in the cars' own reward (--anti-stall), otherwise the shipped recipe (present credit).
# usage (from the repository root, the release binary built): run.sh SEED
set -euo pipefail
seed=$1
TJP=${TJP:-target/release/tjunction-policies}
out=${OUT:-runs/social-stall}; ck=$out/ck-$seed; rep=$out/rep-$seed
mkdir -p $ck $rep
cp -n policies/checkpoints/ego_liu2022.{json,safetensors} $ck/
echo "== $(date -u +%T) guides seed $seed, anti-stall"
$TJP train-social-guides --samples 3000000 --anti-stall --seed $seed --name social_guides --checkpoints $ck --reports $rep --quiet --fresh
echo "== $(date -u +%T) meta"
$TJP train-social-meta --samples 3000000 --anti-stall --seed $seed --name social_meta --guides social_guides --checkpoints $ck --reports $rep --quiet --fresh
echo "== $(date -u +%T) dial"
$TJP dial --policies guides,meta --egos liu2022 --episodes 300 --checkpoints $ck --reports $rep
echo "== $(date -u +%T) done"
