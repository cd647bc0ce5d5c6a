#!/usr/bin/env bash
# Builds the browser demo into web/dist/: the tjunction-web crate for
# wasm32-unknown-unknown in the size-optimised profile `wasm-release`, its JS
# glue from wasm-bindgen (the CLI of the same version as the crate,
# installed if missing), index.html, and the shipped checkpoints with their
# index in web/dist/checkpoints/ (the page fetches them); then prints the
# sizes, raw and gzipped, and fails if the wasm is above the 8 MB budget.
# Serve it with: python3 -m http.server -d web/dist 8000  (then open http://localhost:8000)
set -euo pipefail
cd "$(dirname "$0")/.."

WASM_BINDGEN_VERSION=0.2.130
BUDGET_BYTES=$((8 * 1000 * 1000))

if ! wasm-bindgen --version 2>/dev/null | grep -qx "wasm-bindgen $WASM_BINDGEN_VERSION"; then
  echo "installing wasm-bindgen-cli $WASM_BINDGEN_VERSION"
  # No default features: they are TLS for the test runner's downloads (rustls
  # with aws-lc's C build), which neither the build nor the Node tests use.
  cargo install wasm-bindgen-cli --version "=$WASM_BINDGEN_VERSION" --no-default-features
fi

cargo build --profile wasm-release -p tjunction-web --lib --target wasm32-unknown-unknown
target_dir=$(cargo metadata --format-version 1 --no-deps |
  python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')

rm -rf web/dist
mkdir -p web/dist
wasm-bindgen --target web --no-typescript --remove-name-section --out-dir web/dist \
  "$target_dir/wasm32-unknown-unknown/wasm-release/tjunction_web.wasm"
cp web/index.html web/dist/
mkdir -p web/dist/checkpoints
python3 web/checkpoint_index.py policies/checkpoints > web/dist/checkpoints/index.json
python3 -c 'import json, sys; print("\n".join(json.load(sys.stdin)))' < web/dist/checkpoints/index.json |
  while read -r name; do
    cp "policies/checkpoints/$name.json" "policies/checkpoints/$name.safetensors" web/dist/checkpoints/
  done

wasm=web/dist/tjunction_web_bg.wasm
raw=$(wc -c < "$wasm")
gz=$(gzip -9 -c "$wasm" | wc -c)
awk -v r="$raw" -v g="$gz" 'BEGIN { printf "wasm size: %.2f MB raw, %.2f MB gzip (budget 8 MB raw)\n", r / 1e6, g / 1e6 }'
ck_raw=$(cat web/dist/checkpoints/* | wc -c)
ck_gz=$(cat web/dist/checkpoints/* | gzip -9 | wc -c)
n=$(ls web/dist/checkpoints/*.safetensors | wc -l)
awk -v r="$ck_raw" -v g="$ck_gz" -v n="$n" 'BEGIN { printf "checkpoints: %d, %.2f MB raw, %.2f MB gzip (fetched by the page)\n", n, r / 1e6, g / 1e6 }'
if [ "$raw" -gt "$BUDGET_BYTES" ]; then
  echo "error: $wasm is over the 8 MB budget" >&2
  exit 1
fi
echo "built web/dist/; serve it with: python3 -m http.server -d web/dist 8000"
