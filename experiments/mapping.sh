#!/usr/bin/env bash
set -euo pipefail
pip install -q -e '.[bench]'      # PyTorch (CPU build) for the comparison
python benchmarks/mapping_step.py --json
