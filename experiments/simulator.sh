#!/usr/bin/env bash
set -euo pipefail
python benchmarks/render.py --json
