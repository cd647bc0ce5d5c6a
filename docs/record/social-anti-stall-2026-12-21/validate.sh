#!/usr/bin/env bash
# Validation dial of every anti-stall seed's meta-policy (selection over seeds uses these, never the evaluation dial).
# The rule, fixed before these ran: the highest mean success at beta = 2 and 3, among seeds whose success at beta = -1 is at most 0.05.
set -euo pipefail
TJP=${TJP:-target/release/tjunction-policies}
VAL=6840139347854262272   # the selection probe's validation base: neither the evaluation base nor the egos'
out=${OUT:-runs/social-stall}
echo "seed,beta,success,collision,timeout"
for s in "$@"; do
  $TJP dial --policies meta --egos liu2022 --betas -1,2,3 --episodes 300 --seed $VAL --checkpoints $out/ck-$s --reports $out/val-$s > $out/val-$s.log 2>&1
  grep '^meta,' $out/val-$s/dial.csv | awk -F, -v s=$s '{print s","$3","$4","$5","$6}'
done
