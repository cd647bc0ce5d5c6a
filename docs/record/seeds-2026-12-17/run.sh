#!/bin/bash
# Seed runs of issue 16, in the layout `pipeline --seeds` uses:
# policies/checkpoints/seeds/s{i}/ego_*.{json,safetensors}, reports in policies/reports/seeds/s{i}/.
# Seed of index i: the shipped base seed + 100 i. Run from anywhere, after
# `cargo build --release -p tjunction-policies`:
#   docs/record/seeds-2026-12-17/run.sh wo0 liu1 liu2 ours1 wo1 ours2 wo2 u33 ma
# (u33: the one-seed variant ego_ours_u-3_3; ma: ego_ma2020 with selection;
# both straight into policies/checkpoints, as the pipeline trains them.)
# Each run resumes from its last checkpoint if one is there.
set -u
cd "$(dirname "$0")/../../.."
B=${TJP:-target/release/tjunction-policies}
ours() { # name set i
  local name=$1 set=$2 i=$3 seed=$((51 + 100*$3))
  mkdir -p policies/checkpoints/seeds/s$i policies/reports/seeds/s$i
  $B train-ego --name $name --vae vae_mixed --social $set --social-episode-prob 0.5 --seed $seed \
    --samples 24000000 --select-from 0.5 --select-every 250 --select-episodes 500 \
    --inputs policies/checkpoints --checkpoints policies/checkpoints/seeds/s$i --reports policies/reports/seeds/s$i --quiet
}
liu() { # i
  local i=$1 seed=$((50 + 100*$1))
  mkdir -p policies/checkpoints/seeds/s$i policies/reports/seeds/s$i
  $B train-ego --name ego_liu2022 --lr 1e-3 --seed $seed --samples 10000000 --select-from 0.5 \
    --inputs policies/checkpoints --checkpoints policies/checkpoints/seeds/s$i --reports policies/reports/seeds/s$i --quiet
}
u33() {
  $B train-ego --name ego_ours_u-3_3 --vae vae_mixed --social meta_u-3_3 --social-episode-prob 0.5 --seed 51 \
    --samples 24000000 --select-from 0.5 --select-every 250 --select-episodes 500 \
    --checkpoints policies/checkpoints --reports policies/reports --quiet
}
ma() {
  $B train-ego --name ego_ma2020 --traits labels --vae none --seed 52 --samples 10000000 --select-from 0.5 \
    --checkpoints policies/checkpoints --reports policies/reports --quiet
}
for job in "$@"; do
  echo "== $(date -u +%FT%TZ) start $job"
  case $job in
    ours*) ours ego_ours meta ${job#ours} ;;
    wo*) ours ego_ours_wo_guides meta_wo_guides ${job#wo} ;;
    liu*) liu ${job#liu} ;;
    u33) u33 ;;
    ma) ma ;;
  esac
  echo "== $(date -u +%FT%TZ) end $job rc=$?"
done
