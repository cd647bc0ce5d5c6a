#!/usr/bin/env bash
# Issue 15 probe: the A2C drivers of beta = 1, 2, 3 with the anti-stall term at 24M agent-samples each
# (fresh runs, the default seed, as the pipeline's social stage trains them), then the dial with the
# baseline ego at those beta (500 episodes, the evaluation seeds). The chain is stopped meanwhile.
set -uo pipefail
cd /work/main
TJP=/work/exp/a2c24/tjunction-policies
cp target/release/tjunction-policies $TJP
ck=/work/exp/a2c24/ck; rep=/work/exp/a2c24/rep; mkdir -p $ck $rep
cp -n policies/next/checkpoints/ego_liu2022.{json,safetensors} $ck/
pkill -f "tjunction-policies pipeline"; sleep 5
echo "== $(date -u +%T) a2c 24M"
$TJP train-social-a2c --betas 1,2,3 --samples 24000000 --anti-stall --checkpoints $ck --reports $rep --quiet --fresh
echo "== $(date -u +%T) dial"
$TJP dial --policies a2c --egos liu2022 --betas 1,2,3 --episodes 500 --checkpoints $ck --reports $rep
echo "== $(date -u +%T) done"
nohup target/release/tjunction-policies pipeline --seeds 3 --checkpoints policies/next/checkpoints --reports policies/next/reports > /work/exp/chain/pipeline-6.log 2>&1 &
echo restarted
