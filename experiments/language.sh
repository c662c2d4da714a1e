#!/usr/bin/env bash
set -euo pipefail
escape eval parser --split valid_seen --json
escape eval parser --split dev_unseen --json
escape eval templates --json
python benchmarks/parser.py --json
