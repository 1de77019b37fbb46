#!/usr/bin/env bash
# The learner-efficiency study on Push(cube 0) alone (notes/2026-12-18-learner-efficiency.md):
# each configuration in turn at 2 seeds, then the best at 3 seeds, one at a time, resumable (a
# finished record is skipped, an unfinished one resumes from its checkpoint under
# results/learnability/), then the table.
#   bash benchmarks/learner_efficiency.sh
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=leaderboard/benchmarks/learner_efficiency
run() {  # seeds name hidden batch updates cycles n_envs
  local suffix=""; [ "$1" != 2 ] && suffix="_s$1"
  python benchmarks/learnability.py --module push0 --seeds "$1" --epochs 20 \
    --n-envs "$7" --cycles "$6" --updates "$5" --batch-size "$4" --hidden $3 --stop-at 0.9 \
    --out "$OUT/$2$suffix.json"
}
run 2 w128_b512_r102 "128 128 128" 512  80 25  8
run 2 w128_b1024_r51 "128 128 128" 1024 20 50  8
run 2 w128_b256_r26  "128 128 128" 256  40 100 8
run 2 w128_b256_r13  "128 128 128" 256  40 100 16
run 2 w64_b256_r26   "64 64 64"    256  40 100 8
run 3 w128_b256_r13  "128 128 128" 256  40 100 16   # the best at 2 seeds: its seeds 0-1 again, and seed 2
run 2 w256_b256_r26  "256 256 256" 256  40 100 8
run 2 w256_b512_r102 "256 256 256" 512  80 25  8
python benchmarks/learnability.py study --out "$OUT/README.md" "$OUT"/*.json > /dev/null
