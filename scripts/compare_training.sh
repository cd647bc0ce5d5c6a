#!/usr/bin/env bash
# Do two builds of `tjunction-policies` train the same weights? For a
# refactor that must not change behaviour: eleven tiny runs (train-ego on IDM
# with checkpoint selection, among meta-policy cars with the mixed VAE, with
# Ma et al. 2020's labels, and resumed halfway; the social guides, meta-policy
# and an A2C driver, the guides resumed halfway; VAE windows and
# pretraining), each with both binaries, then the sha256 of every weight file
# compared. Under a minute on 2 cores.
#
# usage: scripts/compare_training.sh OLD_BINARY NEW_BINARY
#   e.g. build the old revision in a worktree: git worktree add /tmp/old REV &&
#   (cd /tmp/old && cargo build --release -p tjunction-policies)
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: $0 OLD_BINARY NEW_BINARY" >&2; exit 2; }
old=$(realpath "$1")
new=$(realpath "$2")
cd "$(dirname "$0")/.."
CK="$PWD/policies/checkpoints"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# Every command's output goes to stderr (the log); stdout is the hashes.
runs() {
  local B=$1 O=$2
  train "$B" "$O" >&2
  (cd "$O" && sha256sum ./*.safetensors | grep -v '[.]resume[.]')
}

train() {
  local B=$1 O=$2
  mkdir -p "$O"
  cp "$CK"/ego_liu2022.* "$O/"
  local common=(--checkpoints "$O" --reports "$O" --quiet)
  local social=(--ego ego_liu2022 --envs 4 --steps 32 --hidden 16 --seed 5)
  "$B" train-ego --name ego_idm "${common[@]}" --vae none --samples 4096 --envs 16 --steps 32 --seed 7 \
    --eval-episodes 4 --select-from 0.5 --select-every 2 --select-episodes 4
  "$B" train-ego --name ego_meta "${common[@]}" --inputs "$CK" --vae vae_mixed --social meta \
    --social-episode-prob 0.5 --samples 4096 --envs 16 --steps 32 --seed 9 --eval-episodes 4
  "$B" train-ego --name ego_labels "${common[@]}" --traits labels --samples 2048 --envs 16 --steps 32 \
    --seed 11 --eval-episodes 4
  for s in 2048 4096; do
    "$B" train-ego --name ego_resumed "${common[@]}" --vae none --samples "$s" --envs 16 --steps 32 --seed 7 \
      --eval-episodes 0
  done
  "$B" train-social-guides --name g "${common[@]}" "${social[@]}" --samples 3000
  "$B" train-social-meta --name m --guides g "${common[@]}" "${social[@]}" --samples 3000
  "$B" train-social-a2c --betas 1 "${common[@]}" --ego ego_liu2022 --envs 4 --hidden 16 --seed 5 --samples 2000
  for s in 1500 3000; do
    "$B" train-social-guides --name g_resumed "${common[@]}" "${social[@]}" --samples "$s"
  done
  "$B" collect --out "$O/w.safetensors" --windows 3000 --seed 3 --envs 8 --held-out 0.2
  "$B" pretrain-vae --data "$O/w.safetensors" --epochs 2 --batch 128 --hidden 16 --seed 3 --eval-windows 200 \
    --out-dir "$O" --name vae_t --reports "$O"
}

runs "$old" "$work/old" > "$work/old.txt" 2> "$work/old.log" || { cat "$work/old.log" >&2; exit 1; }
runs "$new" "$work/new" > "$work/new.txt" 2> "$work/new.log" || { cat "$work/new.log" >&2; exit 1; }
cat "$work/new.txt"
if diff "$work/old.txt" "$work/new.txt" >&2; then
  echo "same weights: $(wc -l < "$work/new.txt") files"
else
  echo "the weights differ (above: < old, > new)" >&2
  exit 1
fi
