#!/bin/sh
# The develop protocol v1 (notes/2026-12-18-develop.md) one cell at a time, a cell per seed
# group of the protocol (4, 4 and 2 seeds: each fits a working session): curious and
# muvfa-random (the primary comparison) for every group first, her-flat after. Resumable
# (finished trials are skipped, an interrupted cell resumes from its checkpoint). COMMIT=1
# commits the store after each cell.
set -e
store=leaderboard/develop/results.sqlite
mkdir -p leaderboard/develop
# The protocol's seed groups, as "0,1,2,3 4,5,6,7 8,9".
groups=$(python -c "from curious_bench import protocol as p
print(' '.join(','.join(map(str, g)) for g in p.get_protocol('develop').seed_groups))")
for pass in "curious muvfa-random" "her-flat"; do
  for group in $groups; do
    seeds=$(echo "$group" | tr , ' ')
    for agent in $pass; do
      # shellcheck disable=SC2086  # the seeds are separate arguments
      curious-bench run --protocol develop --agent "$agent" --seeds $seeds --store "$store" \
        --work-dir results/develop
      if [ -n "$COMMIT" ] && [ -n "$(git status --porcelain -- "$store")" ]; then
        git add -- "$store"
        git commit -q -m "develop v1: $agent, seeds $seeds finished" -- "$store" \
          || echo "run_develop: the commit of $store failed; the next cell retries it"
      fi
    done
  done
done
