#!/usr/bin/env bash
# The README's main command (after set-up): the robot path on the embedded default models.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
hoigpt demo --out "${DEMO_OUT:-demo_out}" "$@"
