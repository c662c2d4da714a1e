#!/usr/bin/env bash
set -euo pipefail
escape alfred replay --split valid_seen --json
escape alfred replay --split train --stride 13 --json
escape expert --split valid_seen --limit 84 --stride 3 --json
escape expert --limit 0 --procedural 80 --json
