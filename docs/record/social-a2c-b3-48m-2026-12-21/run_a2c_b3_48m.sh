#!/usr/bin/env bash
# Issue 15 probe: the A2C driver of beta = 3, whose return still rose at 24M, trained fresh for 48M
# agent-samples (the pipeline's social-stage settings and seed), then the dial with the baseline ego
# at beta = 3 (500 episodes, the evaluation seeds). The chain is stopped meanwhile.
set -uo pipefail
cd /work/main
TJP=/work/exp/a2c48/tjunction-policies
cp target/release/tjunction-policies $TJP
ck=/work/exp/a2c48/ck; rep=/work/exp/a2c48/rep; mkdir -p $ck $rep
cp -n policies/next/checkpoints/ego_liu2022.{json,safetensors} $ck/
pkill -f "tjunction-policies pipeline"; sleep 5
echo "== $(date -u +%T) a2c b3 48M"
$TJP train-social-a2c --betas 3 --samples 48000000 --anti-stall --checkpoints $ck --reports $rep --quiet --fresh
echo "== $(date -u +%T) dial"
$TJP dial --policies a2c --egos liu2022 --betas 3 --episodes 500 --checkpoints $ck --reports $rep
echo "== $(date -u +%T) done"
nohup target/release/tjunction-policies pipeline --seeds 3 --checkpoints policies/next/checkpoints --reports policies/next/reports > /work/exp/chain/pipeline-10.log 2>&1 &
echo restarted
