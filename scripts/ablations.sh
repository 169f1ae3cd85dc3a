#!/usr/bin/env bash
# Train the Table 3 ablations on the short schedule (resumable: rerun to continue), then
# print the table. Usage: scripts/ablations.sh CORPUS_DIR [RUNS_DIR]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
corpus="${1:?usage: scripts/ablations.sh CORPUS_DIR [RUNS_DIR]}"
runs="${2:-runs/ablations}"
names=(short short_joint short_naive short_no_penetration short_no_contact)
for name in "${names[@]}"; do
  out="$runs/$name"
  resume=()
  [ -f "$out/train_state.pt" ] && resume=(--resume)
  echo "== training $name"
  hoigpt train tokenizer --config "config/tokenizer/$name.yaml" --data "$corpus" \
    --out "$out" "${resume[@]}" --no-progress
done
runs_args=()
for name in "${names[@]}"; do runs_args+=("$runs/$name"); done
hoigpt eval tokenizer --runs "${runs_args[@]}" --data "$corpus" --split test \
  --max-sequences "${MAX_SEQUENCES:-40}" --json "$runs/table3.json"
