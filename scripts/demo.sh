#!/usr/bin/env bash
# The README's main command (after set-up): language -> verified trajectory through the
# ROS 2 nodes (generator, planner, captioner, simulated hand) on the embedded default models.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
hoigpt ros-demo --out "${DEMO_OUT:-demo_out}" "$@"
