#!/usr/bin/env bash
# Train the Table 3 ablations on the short schedule (resumable: rerun to continue), then
# print the table. Usage: scripts/ablations.sh CORPUS_DIR [RUNS_DIR]
#
# The geometric-loss variants differ from `short` only in weights that act from
# geo_start_step on, so they branch from `short` there instead of repeating its
# reconstruction phase (the same steps, bit for bit; `hoigpt train tokenizer --branch-from`).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
corpus="${1:?usage: scripts/ablations.sh CORPUS_DIR [RUNS_DIR]}"
runs="${2:-runs/ablations}"
names=(short short_joint short_naive short_no_penetration short_no_contact)
branched=(short_no_penetration short_no_contact)

train() {  # name [extra args...]
  local name="$1"; shift
  local resume=()
  [ -f "$runs/$name/train_state.pt" ] && resume=(--resume)
  echo "== training $name $*"
  hoigpt train tokenizer --config "config/tokenizer/$name.yaml" --data "$corpus" \
    --out "$runs/$name" "${resume[@]}" --quiet "$@"
}

geo=$(python -c "from hoigpt_ros.models.trainer import load_config as c; \
print(c('config/tokenizer/short.yaml')['loss']['geo_start_step'])")
if [ ! -f "$runs/short/train_state.pt" ]; then
  train short --max-steps "$geo"
fi
for name in "${branched[@]}"; do
  if [ ! -f "$runs/$name/train_state.pt" ]; then
    train "$name" --branch-from "$runs/short" --max-steps 0
  fi
done
for name in "${names[@]}"; do train "$name"; done
runs_args=()
for name in "${names[@]}"; do runs_args+=("$runs/$name"); done
hoigpt eval tokenizer --runs "${runs_args[@]}" --data "$corpus" --split test \
  --max-sequences "${MAX_SEQUENCES:-40}" --json "$runs/table3.json"
