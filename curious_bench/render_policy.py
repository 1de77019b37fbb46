"""A video of a trained policy: a trial's latest checkpoint -> `tasks.render.record_episode`.

The trial's cell is rebuilt from the store (task, agent, budget, the cell's seeds) and checked
against the stored cell id, so the checkpoint found is the one this trial wrote.
"""

from __future__ import annotations

import json
import pathlib

import jax

from curious_bench.baselines import checkpoint, train
from curious_bench.baselines.train import SensorPerturbation, TrainConfig
from curious_bench.core.errors import UserError
from curious_bench.protocol import CellSpec, backend_of, cell_id, learner_of, window_of
from curious_bench.runner import seed_keys
from curious_bench.store import Store


def cell_of_trial(store_path, trial: str) -> tuple[CellSpec, int]:
    """(the trial's cell, the trial's seed) from the store."""
    with Store(store_path, create=False) as store:
        every = [m for status in ("finished", "running", "failed")
                 for m in store.trial_meta(status=status)]
    rows = [m for m in every if m["trial_id"] == trial]
    if not rows:
        raise UserError(f"no trial {trial!r} in {store_path}")
    meta = rows[0]
    if meta["status"] == "failed":
        raise UserError(f"trial {trial!r} diverged at epoch {meta['failed_epoch']}: no policy "
                        "to render")
    # The cell's seeds, a diverged one included (the cell id hashes them all)
    siblings = [m for m in every if m["cell_id"] == meta["cell_id"]]
    config = json.loads(meta["config_json"])
    budget = {k: v for k, v in config["train"].items() if k != "_type"}
    seeds = tuple(sorted(m["seed"] for m in siblings))
    fault = config.get("perturbation")
    perturbation = None if fault is None else SensorPerturbation(
        fault["module"], fault["after_epochs"], tuple(fault["offset"]))
    cell = CellSpec(meta["task"], meta["agent"], seeds, TrainConfig(**budget), meta["protocol"],
                    meta["protocol_version"], perturbation,
                    learner_of(config), backend_of(config),
                    window_of(config, meta["agent"]))
    if cell_id(cell) != meta["cell_id"]:
        raise UserError(f"trial {trial!r}: its cell cannot be rebuilt (the task or agent "
                        "registry changed since it ran, or it ran before cells sorted their "
                        "seeds)")
    return cell, meta["seed"]


def trial_policy(store_path, work_dir, trial: str):
    """(env, policy) of a trial: `policy(state) -> action`, the noise-free policy of its latest
    checkpoint, acting on what its sensors report at that epoch (a perturbed trial's faulty
    sensor included)."""
    cell, seed = cell_of_trial(store_path, trial)
    env = cell.make_env()
    return env, cell_policy(env, cell, seed, work_dir)


def cell_policy(env, cell: CellSpec, seed: int, work_dir):
    """The noise-free policy of `seed` in `cell`'s latest checkpoint under `work_dir`."""
    trainer = train.make_train(env, cell.train, cell.agent, cell.perturbation)
    directory = pathlib.Path(work_dir) / "checkpoints" / cell_id(cell)
    like = jax.jit(jax.vmap(trainer.init))(seed_keys(cell.seeds))
    state, _ = checkpoint.restore(directory, like)
    learner = jax.tree.map(lambda x: x[cell.seeds.index(seed)], state.learner)
    policy = trainer.learner.make_policy(
        learner, trainer.obs_offset(state.epoch[cell.seeds.index(seed)]))
    return lambda s: policy(s.obs, s.info["module"], s.info["goals"])


def render_trial(store_path, work_dir, trial: str, module: int, out, rollout_seed: int = 0):
    """Write a video of the trial's policy practising `module` to `out` (the true scene, while
    the policy sees what its sensors report); returns the rendered `tasks.render.Episode`."""
    from curious_bench.tasks import render

    cell, seed = cell_of_trial(store_path, trial)
    env = cell.make_env()
    if not env.renderable:
        raise UserError(f"task {cell.task_id} has no scene to render (a stand-in task)")
    if not 0 <= module < env.num_modules:
        raise UserError(f"module must be in [0, {env.num_modules}), got {module}")
    policy = cell_policy(env, cell, seed, work_dir)
    return render.record_episode(env, policy, jax.random.PRNGKey(rollout_seed), module, out)
