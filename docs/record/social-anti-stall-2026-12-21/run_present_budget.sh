#!/usr/bin/env bash
# The controls of the budget probe, as run: the meta-policy without the anti-stall term, fresh, from the
# 3 M present-credit guides of the same seed (docs/record/social-credit-2026-12-21/run.sh SEED present).
# usage: run_present_budget.sh SEED SAMPLES   (as run: 60 6000000, 61 12000000)
set -euo pipefail
seed=$1; samples=$2
TJP=${TJP:-target/release/tjunction-policies}
src=${SRC:-runs/social-credit}/ck-present-$seed
out=${OUT:-runs/social-present-budget}; ck=$out/ck-$seed-$samples; rep=$out/rep-$seed-$samples
mkdir -p $ck $rep
cp -n $src/{ego_liu2022,social_guides}.{json,safetensors} $ck/
$TJP train-social-meta --samples $samples --seed $seed --name social_meta --guides social_guides --checkpoints $ck --reports $rep --quiet --fresh
$TJP dial --policies meta --egos liu2022 --episodes 300 --checkpoints $ck --reports $rep
