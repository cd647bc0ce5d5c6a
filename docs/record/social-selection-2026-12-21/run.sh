#!/usr/bin/env bash
# Issue 15 probe: does the meta-policy's dial move over its run (so that selection on validation episodes can pay)?
# usage: run.sh SEED  (guides from /work/exp/e15/ck-present-SEED)
set -euo pipefail
seed=$1
TJP=/work/main/target/release/tjunction-policies
VAL=6840139347854262272   # a validation base of its own: neither the evaluation base (eval::EVAL_SEED_BASE) nor the egos' (selection::VALIDATION_SEED_BASE)
d=/work/exp/sel/s$seed; ck=$d/ck; rep=$d/rep; mkdir -p $ck $rep $d/snap
cp -n /work/exp/e15/ck-present-$seed/{ego_liu2022,social_guides}.{json,safetensors} $ck/
echo "== $(date -u +%T) meta seed $seed"
$TJP train-social-meta --samples 3000000 --seed $seed --name social_meta --guides social_guides --checkpoints $ck --reports $rep --quiet --fresh --checkpoint-every 25 &
pid=$!
last=""
while kill -0 $pid 2>/dev/null; do
  if [ -f $ck/social_meta.json ]; then
    u=$(python3 -c "import json;print(json.load(open('$ck/social_meta.json'))['notes']['updates'])" 2>/dev/null || echo "")
    if [ -n "$u" ] && [ "$u" != "$last" ]; then
      s=$d/snap/u$(printf %04d $u); mkdir -p $s
      cp $ck/social_meta.safetensors $ck/social_meta.json $s/
      ln -sf $ck/ego_liu2022.json $ck/ego_liu2022.safetensors $s/
      last=$u
    fi
  fi
  sleep 1
done
wait $pid
echo "== $(date -u +%T) validation dials"
for s in $d/snap/u*; do
  $TJP dial --policies meta --egos liu2022 --betas -1,2,3 --episodes 200 --seed $VAL --checkpoints $s --reports $s > $s/dial.log 2>&1
  echo "$(basename $s) $(grep '^meta' $s/dial.csv | tr '\n' ' ')"
done
echo "== $(date -u +%T) done"
