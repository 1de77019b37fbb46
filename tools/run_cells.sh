#!/bin/sh
# Run a protocol (or a scaling study's protocol) one cell at a time into a committed store:
#   COMMIT=1 sh tools/run_cells.sh PROTOCOL STORE [AGENT...]
# The cells are the protocol's own (one per task, agent and seed group, in its order), each a
# `curious-bench run` of its own, so a session that ends mid-study loses at most one cell.
# Resumable: finished trials are skipped and an interrupted cell resumes from its checkpoint
# under results/<protocol>/. COMMIT=1 commits the store after each cell that changed it, so a
# later session on another machine resumes from the repository.
set -e
if [ $# -lt 2 ]; then
  echo "usage: [COMMIT=1] sh tools/run_cells.sh PROTOCOL STORE [AGENT...]" >&2
  exit 2
fi
protocol=$1
store=$2
shift 2
# One line per cell: "task agent seed,seed,..."; an unknown protocol or agent fails here.
cells=$(python - "$protocol" "$@" <<'EOF'
import sys

from curious_bench import protocol as proto
from curious_bench.core.errors import UserError

try:
    p = proto.get_protocol(sys.argv[1])
    for c in p.cells(agents=tuple(sys.argv[2:]) or None):
        print(c.task_id, c.agent_name, ",".join(map(str, c.seeds)))
except UserError as e:
    sys.exit(f"run_cells: {e}")
EOF
)
mkdir -p "$(dirname "$store")"
echo "$cells" | while read -r task agent seeds; do
  # shellcheck disable=SC2046  # the seeds are separate arguments
  curious-bench run --protocol "$protocol" --task "$task" --agent "$agent" \
    --seeds $(echo "$seeds" | tr , ' ') --store "$store" --work-dir "results/$protocol" </dev/null
  if [ -n "$COMMIT" ] && [ -n "$(git status --porcelain -- "$store")" ]; then
    git add -- "$store"
    git commit -q -m "$protocol: $agent on $task, seeds $seeds finished" -- "$store" \
      || echo "run_cells: the commit of $store failed; the next cell retries it"
  fi
done
