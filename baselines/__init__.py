"""The agents: a shared DDPG + M-UVFA + HER learner and its module selectors.

  networks   M-UVFA input layout, actor/critic MLPs, running obs/goal normaliser
  replay     episode replay buffer (pytree) with in-jit HER "future" relabelling
  ddpg       DDPG losses, update, Polyak targets, exploration
  selectors  module selectors as (init, probs, update) pure functions
  train      make_train(env, config, selector) -> train(key): the whole run as one XLA program
  standin    a cheap pure-JAX task with the real env's interface, for fast learner tests
"""
