"""The agents: M-UVFA + HER learners (DDPG, TD3) and module selectors.

  networks   M-UVFA input layout, actor/critic MLPs, running obs/goal normaliser
  replay     episode replay buffer (pytree) with in-jit HER "future" relabelling
  learners   the learner seam: init / act / explore / update / end_cycle, make_policy
  ddpg       DDPG losses, update, Polyak targets, exploration (every agent's default learner)
  td3        TD3: twin critics, target smoothing, delayed actor (the example of a new learner)
  selectors  module selectors as (init, probs, update, diagnostics) pure functions
  train      make_train(env, config, agent, perturbation) -> Trainer: init(key) and
             run(state, n_epochs), the whole run as one XLA program
  agents     frozen agent configs and their registry (curious, muvfa-random, ...)
  example_competence   an agent added from outside the core (docs/agents.md: "Adding an agent")
"""

# Importing the package registers every shipped agent, so `agents.get(name)` sees them all.
from . import agents, example_competence, td3  # noqa: E402,F401

agents.mark_shipped()

