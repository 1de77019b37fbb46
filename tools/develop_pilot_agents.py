"""Plug-in agents for the develop pilot (notes/2026-12-22-develop-pilot.md): CURIOUS with one
part taken out, to find which part of R2P4D stops Push.

    CURIOUS_BENCH_AGENT_MODULES=develop_pilot_agents PYTHONPATH=tools \\
        curious-bench run --protocol develop-pilot --agent curious-uniform-replay --seeds 104 105
"""

import dataclasses

from curious_bench.baselines import agents

CURIOUS_UNIFORM_REPLAY = agents.register(dataclasses.replace(
    agents.get("curious"), name="curious-uniform-replay",
    description="CURIOUS without interest replay: LP selection; each replayed transition "
                "keeps its episode's module, drawn uniformly from the whole buffer",
    interest_replay=False))
