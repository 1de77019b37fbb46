"""A plug-in agent, complete: CURIOUS with a greedier learning-progress selector.

Run it beside the baselines (from this folder, or with it on PYTHONPATH):

    CURIOUS_BENCH_AGENT_MODULES=my_agents curious-bench run --protocol allocation
    curious-bench leaderboard

`curious-bench list` then names `my-agent`; every protocol that runs plug-ins runs it, and the
leaderboard marks it against `muvfa-random`. An agent is data (`agents.Agent`): change its
selector, self-evaluation share, replay or learner; docs/agents.md says what each field does.
"""

import dataclasses

from curious_bench.baselines import agents, selectors

MY_AGENT = agents.register(dataclasses.replace(
    agents.get("curious"), name="my-agent",
    description="CURIOUS with eps 0.2: half its uniform floor, more rollouts by LP",
    selector=selectors.LearningProgress(eps=0.2)))
