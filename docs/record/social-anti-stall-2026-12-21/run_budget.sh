#!/usr/bin/env bash
# Issue 15 probe: the anti-stall meta-policy at a larger budget (SAMPLES, default 6 M agent-samples, a fresh run), from the 3 M guides of the same seed (run.sh first).
set -euo pipefail
seed=$1
TJP=${TJP:-target/release/tjunction-policies}
src=${SRC:-runs/social-stall}/ck-$seed
out=${OUT:-runs/social-stall-6m}; ck=$out/ck-$seed; rep=$out/rep-$seed
mkdir -p $ck $rep
cp -n $src/{ego_liu2022,social_guides}.{json,safetensors} $ck/
echo "== $(date -u +%T) meta ${SAMPLES:-6000000} seed $seed, anti-stall"
$TJP train-social-meta --samples ${SAMPLES:-6000000} --anti-stall --seed $seed --name social_meta --guides social_guides --checkpoints $ck --reports $rep --quiet --fresh
echo "== $(date -u +%T) dial"
$TJP dial --policies meta --egos liu2022 --episodes 300 --checkpoints $ck --reports $rep
echo "== $(date -u +%T) done"
