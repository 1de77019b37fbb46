"""The whole training run as one XLA program (purejaxrl style).

`make_train(env, config, agent)` returns a `Trainer`:
  trainer.init(key) -> TrainState
  trainer.run(state, n_epochs) -> (state, records)   # resumable: run(run(s, a), b) == run(s, a+b)
  trainer(key) -> (state, records)                   # init + config.n_epochs epochs
built from nested `lax.scan`s: epochs -> cycles -> [collect n_envs episodes (each a noise-free
self-evaluation with probability agent.self_eval_p, else an exploration rollout of a module from
the selector), update the selector from the self-evaluations, store all episodes, update the
normaliser, n_updates learner updates (split over module buffers with agent.interest_replay),
the learner's end of cycle (Polyak targets)] then a noise-free external evaluation, which never
feeds the selector. The learner (DDPG, TD3, ...) is reached only through its
`learners.LearnerOps`.
`jax.jit(jax.vmap(trainer))(keys)` runs several seeds in one compile. `records` holds one entry
per epoch (leading axis n_epochs), among them the selector's `competence`, `lp` and
`selector_probs` (each (N,) per epoch) and `self_eval_share`.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from curious_bench.core.errors import UserError
from curious_bench.core.identity import added_field, named

from . import agents, goal_layouts, learners, replay
from . import selectors as sel


def _budget(default: int, help: str):
    """A budget field; `help` is what the CLI shows for its override (`--n-envs`, ...)."""
    return dataclasses.field(default=default, metadata={"help": help})


@named("TrainConfig")
@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """A training budget.

    Validated here, the one place, whoever built it; each field's `help` metadata is the text
    of its CLI override (`--n-envs`, ...).

    Attributes:
        n_envs: exploration rollouts per cycle (Baselines: rollout_batch_size per worker).
        n_epochs: epochs.
        cycles_per_epoch: cycles per epoch.
        n_updates: learner updates per cycle.
        batch_size: the minibatch size (must fit in the buffer's transitions).
        buffer_episodes: the replay buffer in episodes (20 000: 1e6 transitions at T = 50, as
            Baselines); at least one cycle's `n_envs`.
        n_eval: noise-free evaluation episodes per epoch, spread evenly over the achievable
            modules.
        her_k: HER 'future' ratio, relabel probability 1 - 1/(1+k); 0 is no relabelling.
        stop_at: end a seed's trial once its mean eval success has reached this level in two
            epochs in a row (one evaluation is noisy; the second shows it held); added for the
            learnability protocols; None, as every earlier trial, runs all `n_epochs`.

    Raises:
        UserError: a count below 1, a negative `her_k`, `stop_at` outside (0, 1], or
            `buffer_episodes` < `n_envs` (one line at the CLI).
    """

    n_envs: int = _budget(2, "exploration rollouts per cycle (Baselines: rollout_batch_size per "
                             "worker)")
    n_epochs: int = _budget(50, "epochs")
    cycles_per_epoch: int = _budget(10, "cycles per epoch")
    n_updates: int = _budget(40, "learner updates per cycle")
    batch_size: int = _budget(256, "the minibatch size (must fit in the buffer's transitions)")
    buffer_episodes: int = _budget(20_000, "the replay buffer in episodes (20 000: 1e6 "
                                           "transitions at T = 50, as Baselines)")
    n_eval: int = _budget(10, "noise-free evaluation episodes per epoch, spread evenly over "
                              "the achievable modules")
    her_k: int = _budget(4, "HER 'future' ratio: relabel probability 1 - 1/(1+k)")
    stop_at: float | None = added_field(
        None, help="end a seed's trial once its mean eval success has reached this level in "
        "two epochs in a row (one evaluation is noisy; the second shows it held); the cell "
        "runs until every seed has, or n_epochs")

    def __post_init__(self):
        for name in ("n_envs", "n_epochs", "cycles_per_epoch", "n_updates", "batch_size",
                     "buffer_episodes", "n_eval"):
            if getattr(self, name) < 1:
                raise UserError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.her_k < 0:  # 0 is no relabelling; a negative ratio has no relabel probability
            raise UserError(f"her_k must be >= 0, got {self.her_k}")
        if self.stop_at is not None and not 0.0 < self.stop_at <= 1.0:
            raise UserError(f"stop_at must be in (0, 1], got {self.stop_at}")
        if self.n_envs > self.buffer_episodes:
            raise UserError(f"buffer_episodes ({self.buffer_episodes}) must hold at least one "
                            f"cycle's n_envs ({self.n_envs}) episodes")


@named("SensorPerturbation")
@dataclasses.dataclass(frozen=True)
class SensorPerturbation:
    """A sensory failure: one module's outcome entity seen shifted, from an epoch on.

    SPEC §4 finding 5 (the original perturbed one module's outcome observations at epoch 250).
    Only observations change: the true state, rewards, success and the outcomes HER relabels
    with stay true, so the module's competence drops until the agent relearns it through its
    faulty sensor.

    Attributes:
        module: the module whose outcome entity is perceived shifted (a module name of the
            task).
        after_epochs: epochs done before the shift applies, to every rollout and evaluation
            from then on.
        offset: the shift in metres, (x, y, z).

    Raises:
        UserError: a negative `after_epochs`, or an `offset` without 3 coordinates.
    """

    module: str
    after_epochs: int
    offset: tuple[float, float, float] = (0.1, 0.1, 0.0)

    def __post_init__(self):
        if self.after_epochs < 0:
            raise UserError(f"perturbation after_epochs must be >= 0, got {self.after_epochs}")
        if len(self.offset) != 3:
            raise UserError(f"perturbation offset must have 3 coordinates, got {self.offset}")

    def module_index(self, module_names) -> int:
        """Finds `module` among a task's modules.

        Args:
            module_names (Iterable[str]): the task's module names, in order.

        Returns:
            The index of `module` in `module_names`.

        Raises:
            UserError: the task has no such module (the message lists its modules).
        """
        names = list(module_names)
        if self.module not in names:
            raise UserError(f"perturbation names module {self.module!r}; the task's modules: "
                             f"{', '.join(names)}")
        return names.index(self.module)

    def obs_offset(self, env) -> np.ndarray:
        """The perturbation as a vector to add to `env`'s observations.

        Args:
            env (ModularEnv): the task (its `sensor_offset` maps the shift to observation
                dims).

        Returns:
            (obs_size,) vector that shifts the module's outcome entity by `offset`.
        """
        return env.sensor_offset(self.module_index(env.config.module_names), self.offset)


@struct.dataclass
class TrainState:
    """Everything a run carries from epoch to epoch: `Trainer.run` resumes from it.

    Attributes:
        learner: the learner's state (`ddpg.Learner`, `td3.TD3State`, ...).
        buffer: the replay buffer.
        selector: the module selector's state.
        key: the run's PRNG key.
        epoch: () int32, epochs completed, so a resumed run counts env steps on.
    """

    learner: Any
    buffer: replay.ReplayBuffer
    selector: Any
    key: jax.Array
    epoch: jax.Array


def rollout(env, learner, ops: learners.LearnerOps, key: jax.Array,
            module: jax.Array, noisy, obs_offset: jax.Array | None = None
            ) -> tuple[replay.Episodes, jax.Array]:
    """Rolls out one episode of `module`.

    Args:
        env (ModularEnv): the task.
        learner (Any): the learner's state.
        ops: the learner's functions.
        key: PRNG key for the reset and the exploration noise.
        module: () int32, the module the episode practises.
        noisy (bool | jax.Array): exploration noise on; a Python bool or a traced () bool
            (self-evaluation rollouts are noise-free).
        obs_offset: added to every observation the agent perceives (and stores), or None.

    Returns:
        The episode (no leading axis) and its final-step success.
    """
    reset_key, noise_key = jax.random.split(key)
    first = env.reset(reset_key, module)
    perceive = (lambda obs: obs) if obs_offset is None else (lambda obs: obs + obs_offset)
    policy = ops.make_policy(learner)  # on the perceived obs, which the episode stores

    def step(state, step_key):
        info = state.info
        obs = perceive(state.obs)
        action = policy(obs, info["module"], info["goals"], step_key, noisy)
        seen = (obs, info["outcomes"], info["gripper"], info["goals"])
        return env.step(state, action), (seen, action)

    horizon = env.config.episode_length
    last, (seen, actions) = jax.lax.scan(step, first, jax.random.split(noise_key, horizon))
    final = (perceive(last.obs), last.info["outcomes"], last.info["gripper"], last.info["goals"])
    obs, outcomes, gripper, goals = jax.tree.map(
        lambda xs, x: jnp.concatenate([xs, x[None]]), seen, final)
    episode = replay.Episodes(obs=obs, actions=actions, outcomes=outcomes, gripper=gripper,
                              goals=goals, module=last.info["module"], moved=last.info["moved"])
    return episode, last.metrics["success"]


@functools.lru_cache(maxsize=16)
def _episode(env, ops: learners.LearnerOps):
    """`rollout` on `env` under `ops` as one jitted function: JAX keeps its trace, so a program
    that rolls out in several places (exploration, evaluation) traces the physics once."""
    return jax.jit(lambda learner, key, module, noisy, obs_offset:
                   rollout(env, learner, ops, key, module, noisy, obs_offset))


def rollouts(env, learner, ops, key, modules, noisy, obs_offset=None):
    """Rolls out one episode per entry of `modules`, vmapped.

    Args:
        env (ModularEnv): the task.
        learner (Any): the learner's state.
        ops (learners.LearnerOps): the learner's functions.
        key (jax.Array): PRNG key, split over the rollouts.
        modules (jax.Array): (B,) int32 modules, one per rollout.
        noisy (bool | jax.Array): a Python bool for all rollouts, or a (B,) bool array, one
            flag per rollout; passed on as data either way, so every call shares one trace.
        obs_offset (jax.Array | None): added to every perceived observation, or None.

    Returns:
        (tuple[replay.Episodes, jax.Array]): the B episodes and their (B,) final-step
            successes.
    """
    keys = jax.random.split(key, modules.shape[0])
    noisy = jnp.broadcast_to(jnp.asarray(noisy, bool), modules.shape)
    return jax.vmap(_episode(env, ops), in_axes=(None, 0, 0, 0, None))(
        learner, keys, modules, noisy, obs_offset)


def plan_rollouts(selector: sel.ModuleSelector, selector_state, key: jax.Array, n: int,
                  self_eval_p: float, num_modules: int) -> tuple[jax.Array, jax.Array]:
    """Plans one cycle's rollouts (Algorithm 1 of the appendix).

    Each rollout is, with probability `self_eval_p`, a noise-free self-evaluation of a module
    drawn uniformly over all N modules (distractors included, so every module's competence is
    measured); otherwise an exploration rollout of a module drawn from the selector.

    Args:
        selector: the selector's functions.
        selector_state (Any): its state.
        key: PRNG key.
        n: rollouts in the cycle.
        self_eval_p: probability that a rollout is a self-evaluation.
        num_modules: N, the task's module count.

    Returns:
        (n,) int32 modules and (n,) bool self-evaluation flags.
    """
    eval_key, uniform_key, select_key = jax.random.split(key, 3)
    self_eval = jax.random.uniform(eval_key, (n,)) < self_eval_p
    uniform_modules = jax.random.randint(uniform_key, (n,), 0, num_modules)
    chosen = sel.select(selector, selector_state, select_key, n)
    return jnp.where(self_eval, uniform_modules, chosen).astype(jnp.int32), self_eval


def update_normaliser(learner, env, config: TrainConfig, episodes: replay.Episodes,
                      key: jax.Array):
    """Updates the input normaliser from a cycle's new episodes, as Baselines.

    Args:
        learner (Any): the learner's state.
        env (ModularEnv): the task (its `compute_reward` scores relabelled goals).
        config: the budget (`her_k` sets the relabel probability).
        episodes: the cycle's new episodes only.
        key: PRNG key for sampling and relabelling.

    Returns:
        (Any): the learner's state with `norm` updated from HER-relabelled transitions drawn
            from `episodes`.
    """
    n = episodes.module.shape[0]
    fresh = replay.ReplayBuffer(episodes, jnp.zeros((), jnp.int32), jnp.asarray(n, jnp.int32))
    batch = learner.layout.sample(fresh, key, n * episodes.horizon, env.compute_reward,
                                  relabel_p=replay.future_p(config.her_k))
    norm = learner.layout.norm_update(learner.norm, batch.obs, batch.module, batch.goal)
    return learner.replace(norm=norm)


def interest_sampler(probs: jax.Array, batch_size: int) -> dict:
    """`replay.sample` arguments for prioritized interest replay (SPEC section 2).

    Module i's buffer is the episodes in which module i's outcome moved (`replay.moved_weights`:
    one buffer with per-module masks samples the same distribution as N separate buffers).
    A minibatch takes floor(N_mb p_i) transitions from buffer i, the leftover slots going to
    the largest remainders (`selectors.minibatch_split`); each sample is trained as module i
    (descriptor substitution) on module i's goal, relabelled by HER with p = 0.8, reward
    recomputed. The "nothing moved" episodes (the N+1-th buffer) stay stored but are never
    drawn while a module's buffer is non-empty: no module has any outcome change to learn
    from in them. While module i's buffer is empty, its slots fall back to uniform over all
    stored episodes (still as module i), so the batch keeps its size and the split its shares.

    Args:
        probs: (N,) module probabilities p (the selector's).
        batch_size: N_mb, the minibatch size.

    Returns:
        `train_module` and `weight_row`: the (batch_size,) module each slot is trained as.
    """
    train_module = sel.minibatch_split(probs, batch_size)
    return dict(train_module=train_module, weight_row=train_module)


def learn(learner, buffer, env, config: TrainConfig, agent: agents.Agent, key,
          module_probs: jax.Array | None = None, ops: learners.LearnerOps | None = None):
    """Runs one cycle's learner updates.

    `config.n_updates` learner steps on minibatches from the buffer, then the learner's end of
    cycle (one Polyak target update).

    Args:
        learner (Any): the learner's state.
        buffer (replay.ReplayBuffer): the replay buffer.
        env (ModularEnv): the task (its `compute_reward` scores relabelled goals).
        config: the budget (`n_updates`, `batch_size`, `her_k`).
        agent: the agent; with `agent.interest_replay`, minibatches are split over module
            buffers by `module_probs`, otherwise each transition keeps its episode's module.
        key (jax.Array): PRNG key, split over the updates.
        module_probs: (N,) the selector's probabilities; used only with interest replay.
        ops: the learner's functions (None: `agent.learner_ops()`).

    Returns:
        (tuple[Any, dict]): the learner's state and the updates' metrics, each averaged over
            the cycle.
    """
    ops = ops or agent.learner_ops()
    interest = {}
    if agent.interest_replay:
        interest = interest_sampler(module_probs, config.batch_size)
        interest["episode_weights"] = replay.moved_weights(buffer)

    def one_update(learner, update_key):
        batch = learner.layout.sample(buffer, update_key, config.batch_size, env.compute_reward,
                                      relabel_p=replay.future_p(config.her_k), **interest)
        return ops.update(learner, batch, update_key)

    learner, metrics = jax.lax.scan(one_update, learner, jax.random.split(key, config.n_updates))
    return ops.end_cycle(learner), jax.tree.map(jnp.mean, metrics)


def all_finite(tree) -> jax.Array:
    """Checks a pytree for divergence.

    Args:
        tree (Any): any pytree.

    Returns:
        () bool, True when every floating-point leaf is finite (no NaN or inf).
    """
    leaves = [jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(tree)
              if jnp.issubdtype(jnp.asarray(x).dtype, jnp.floating)]
    return jnp.all(jnp.stack(leaves)) if leaves else jnp.asarray(True)


def eval_modules(env, n_eval: int) -> np.ndarray:
    """The modules of an epoch's evaluation episodes.

    Round-robin over the achievable modules, so per-module counts are balanced (goals stay
    random).

    Args:
        env (ModularEnv): the task.
        n_eval: evaluation episodes.

    Returns:
        (n_eval,) int32 module ids.
    """
    achievable = np.flatnonzero(np.asarray(env.modules.achievable))
    return achievable[np.arange(n_eval) % achievable.size].astype(np.int32)


def evaluate(env, learner, config: TrainConfig, ops: learners.LearnerOps, key,
             obs_offset=None) -> dict:
    """The external evaluation: noise-free episodes, never stored, never fed to the selector.

    An episode for module i succeeds when module i's final-step constraint holds; a flat-HER
    policy is given all modules' goals (see `goal_layouts`).

    Args:
        env (ModularEnv): the task.
        learner (Any): the learner's state.
        config: the budget (`n_eval` episodes, over `eval_modules`).
        ops: the learner's functions.
        key (jax.Array): PRNG key.
        obs_offset (jax.Array | None): added to every perceived observation, or None.

    Returns:
        `eval_success`, (N,) success per module (NaN where not evaluated), and
            `eval_success_mean`, its mean over the evaluated (achievable) modules.
    """
    modules = jnp.asarray(eval_modules(env, config.n_eval))
    _, success = rollouts(env, learner, ops, key, modules, noisy=False, obs_offset=obs_offset)
    one_hot = jax.nn.one_hot(modules, env.num_modules)
    count = one_hot.sum(0)
    per_module = jnp.where(count > 0, (one_hot * success[:, None]).sum(0) / count, jnp.nan)
    return {"eval_success": per_module, "eval_success_mean": jnp.nanmean(per_module)}


class Trainer:
    """The training program of one (task, agent, budget); every method is pure and jittable.

    Args:
        env (ModularEnv): the task.
        config: the budget.
        agent: the agent.
        perturbation: a sensory failure to apply during the run, or None.
    """

    def __init__(self, env, config: TrainConfig, agent: agents.Agent,
                 perturbation: SensorPerturbation | None = None):
        self.env, self.config, self.agent = env, config, agent
        self.selector = agent.selector.build()
        self.learner = agent.learner_ops()
        self.perturbation = perturbation
        self._offset = None if perturbation is None else jnp.asarray(perturbation.obs_offset(env))

    def program_identity(self) -> tuple:
        """What `run` bakes into its program, on top of the env and the state's shapes.

        Trainers with equal identity on the same env trace the same program, so a runner may
        compile it once for all of them: e.g. curious, muvfa-random and inverse-competence,
        whose selectors differ only in data.

        Returns:
            The budget (but not `n_epochs` or `stop_at`, which only the harness reads), the
                agent's fields that shape the loop (not its name, description or selector
                config), the selector's functions and the perturbation.
        """
        loop = dataclasses.replace(self.agent, name="", description="", selector=None)
        return (dataclasses.replace(self.config, n_epochs=1, stop_at=None), loop,
                sel.program_functions(self.selector), self.perturbation)

    def obs_offset(self, epochs_done: jax.Array) -> jax.Array | None:
        """What the agent's sensors add to observations.

        Args:
            epochs_done: () int32, epochs completed.

        Returns:
            The perturbation's offset once it applies, zeros before; None when the run has no
                perturbation (and then no op in the program either).
        """
        if self._offset is None:
            return None
        active = epochs_done >= self.perturbation.after_epochs
        return jnp.where(active, self._offset, jnp.zeros_like(self._offset))

    def init(self, key: jax.Array) -> TrainState:
        """A fresh run's state.

        Args:
            key: PRNG key of the run (one seed).

        Returns:
            Initial learner, empty buffer, the selector's initial state, epoch 0.
        """
        return self.init_with(key, self.selector.init(self.env.num_modules))

    def init_with(self, key: jax.Array, selector_state) -> TrainState:
        """`init` with the selector's initial state given, as data.

        Trainers of equal `program_identity` then share one compiled init too (the runner's).

        Args:
            key: PRNG key of the run (one seed).
            selector_state (Any): the selector's initial state.

        Returns:
            Initial learner, empty buffer, `selector_state`, epoch 0.
        """
        env, config, agent = self.env, self.config, self.agent
        learner_key, key = jax.random.split(key)
        learner = self.learner.init(learner_key, env.observation_size, env.num_modules,
                                    env.action_size, goal_layouts.get(agent.goal_layout))
        buffer = replay.init(config.buffer_episodes, env.config.episode_length,
                             env.observation_size, env.num_modules, env.action_size)
        return TrainState(learner, buffer, selector_state, key, jnp.zeros((), jnp.int32))

    def cycle(self, state: TrainState, _):
        """One cycle, as a `lax.scan` body: collect, update the selector, store, learn."""
        env, config, agent, selector = self.env, self.config, self.agent, self.selector
        key, module_key, collect_key, norm_key, learn_key = jax.random.split(state.key, 5)
        modules, self_eval = plan_rollouts(selector, state.selector, module_key, config.n_envs,
                                           agent.self_eval_p, env.num_modules)
        episodes, success = rollouts(env, state.learner, self.learner, collect_key, modules,
                                     noisy=~self_eval, obs_offset=self.obs_offset(state.epoch))
        # Self-evaluation episodes are stored and trained on too; only they feed competence.
        selector_state = selector.update(state.selector, modules, success, self_eval)
        buffer = replay.add(state.buffer, episodes)
        learner = update_normaliser(state.learner, env, config, episodes, norm_key)
        learner, metrics = learn(learner, buffer, env, config, agent, learn_key,
                                 selector.probs(selector_state), self.learner)
        metrics["train_success"] = success.mean()
        metrics["self_eval_share"] = self_eval.mean()
        return state.replace(learner=learner, buffer=buffer, selector=selector_state,
                             key=key), metrics

    def epoch(self, state: TrainState, _):
        """One epoch, as a `lax.scan` body: `cycles_per_epoch` cycles, then the evaluation."""
        state, metrics = jax.lax.scan(self.cycle, state, None, self.config.cycles_per_epoch)
        key, eval_key = jax.random.split(state.key)
        records = jax.tree.map(jnp.mean, metrics)
        # Divergence: the run stores such a trial as failed at this epoch, not as a result.
        records["finite"] = all_finite(state.learner) & all_finite(metrics)
        records.update(evaluate(self.env, state.learner, self.config, self.learner, eval_key,
                                self.obs_offset(state.epoch)))
        records["selector_probs"] = self.selector.probs(state.selector)
        records.update(self.selector.diagnostics(state.selector))  # competence, lp: (N,)
        epoch = state.epoch + 1
        records["epoch"] = epoch
        records["episodes"] = epoch * self.episodes_per_epoch
        records["env_steps"] = records["episodes"] * self.env.config.episode_length
        return state.replace(key=key, epoch=epoch), records

    @property
    def episodes_per_epoch(self) -> int:
        """Training episodes collected per epoch (evaluation episodes are not counted)."""
        return self.config.cycles_per_epoch * self.config.n_envs

    def run(self, state: TrainState, n_epochs: int):
        """Trains `n_epochs` more epochs from `state`; resumable (a epochs, then b, is a + b).

        Args:
            state: where the run is (`init`'s, or an earlier `run`'s).
            n_epochs: epochs to run, a static count.

        Returns:
            (tuple[TrainState, dict]): the state after them, and their records (leading axis
                n_epochs).
        """
        return jax.lax.scan(self.epoch, state, None, n_epochs)

    def __call__(self, key: jax.Array):
        """`init`, then `config.n_epochs` epochs: one seed's whole run.

        Args:
            key: PRNG key of the run; `jax.jit(jax.vmap(trainer))(keys)` runs several seeds in
                one compile.

        Returns:
            (tuple[TrainState, dict]): the final state, and the records (leading axis
                n_epochs).
        """
        return self.run(self.init(key), self.config.n_epochs)


def make_train(env, config: TrainConfig, agent: agents.Agent = agents.MUVFA_RANDOM,
               perturbation: SensorPerturbation | None = None) -> Trainer:
    """Builds the whole run of `agent` on `env` under `config`.

    Args:
        env (ModularEnv): the task (`tasks.make(...)`).
        config: the budget.
        agent: the agent (default: muvfa-random).
        perturbation: a sensory failure to apply during the run, or None.

    Returns:
        The `Trainer`; `make_train(...)(key)` trains one seed.
    """
    return Trainer(env, config, agent, perturbation)
