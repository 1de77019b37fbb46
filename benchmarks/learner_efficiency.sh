#!/usr/bin/env bash
# The learner-efficiency study on Push(cube 0) alone (notes/2026-12-18-learner-efficiency.md):
# each configuration in turn, 2 seeds, resumable (a finished record is skipped, an unfinished
# one resumes from its checkpoint under results/learnability/), then the table.
#   bash benchmarks/learner_efficiency.sh [SEEDS]
set -euo pipefail
cd "$(dirname "$0")/.."
SEEDS="${1:-2}"
OUT=leaderboard/benchmarks/learner_efficiency
run() {  # name hidden batch updates cycles n_envs
  local suffix=""; [ "$SEEDS" != 2 ] && suffix="_s$SEEDS"
  python benchmarks/learnability.py --module push0 --seeds "$SEEDS" --epochs 20 \
    --n-envs "$6" --cycles "$5" --updates "$4" --batch-size "$3" --hidden $2 --stop-at 0.9 \
    --out "$OUT/$1$suffix.json"
}
run w128_b512_r102 "128 128 128" 512  80 25  8
run w128_b1024_r51 "128 128 128" 1024 20 50  8
run w128_b256_r26  "128 128 128" 256  40 100 8
run w128_b256_r13  "128 128 128" 256  40 100 16
run w64_b256_r26   "64 64 64"    256  40 100 8
run w256_b256_r26  "256 256 256" 256  40 100 8
run w256_b512_r102 "256 256 256" 512  80 25  8
python benchmarks/learnability.py study --out "$OUT/README.md" "$OUT"/*.json > /dev/null
