"""Stable-Baselines3 TD3 + HER on a curious_bench module through the Gymnasium adapter.

    pip install stable-baselines3            # and torch; neither is a curious_bench dependency
    python examples/sb3_her.py --task ModularFetch-4M-v2 --module push0 --timesteps 2000

This is the usage a Gymnasium user expects: `GymGoalEnv` is a goal env (dict observations,
`compute_reward`), so SB3's `HerReplayBuffer` relabels its transitions with the task's own
reward, with SB3's defaults (no `copy_info_dict`: an adapter with a fixed module needs no infos).
The default run is a short check that everything connects, not a learning result: SB3 steps one
unbatched env and takes one update per step, so on a 2-core CPU 3 000 steps took 547 s (torch
2.14.1, SB3 2.9.2, with another job running; eval success 0.2 on Push, about what a policy that
leaves the cube gets). Reach is learned in about 10^4-10^5 env steps, Push needs about 10^6 at
the Baselines budget (`curious-bench learnability` has what this project's own learner needs).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import tyro

from curious_bench.tasks.gym_adapter import GymGoalEnv


@dataclasses.dataclass
class Args:
    task: str = "ModularFetch-4M-v2"
    module: str = "push0"  # the module every episode practises (its name in the task)
    timesteps: int = 2_000  # training env steps
    eval_episodes: int = 10
    seed: int = 0


def success_rate(model, env: GymGoalEnv, episodes: int, seed: int) -> float:
    """Share of noise-free episodes whose last step succeeds (the protocol's evaluation)."""
    successes = []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        successes.append(float(info["is_success"]))
    return float(np.mean(successes))


def main(args: Args) -> dict:
    try:
        from stable_baselines3 import TD3, HerReplayBuffer
        from stable_baselines3.common.noise import NormalActionNoise
    except ImportError:
        raise SystemExit("this example needs Stable-Baselines3: pip install stable-baselines3")
    probe = GymGoalEnv(args.task)
    if args.module not in probe.module_names:
        raise SystemExit(f"{args.task} has no module {args.module!r}; its modules: "
                         f"{', '.join(probe.module_names)}")
    module = probe.module_names.index(args.module)
    env = GymGoalEnv(args.task, module=module)
    n_actions = env.action_space.shape[0]
    model = TD3("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
                action_noise=NormalActionNoise(np.zeros(n_actions), 0.2 * np.ones(n_actions)),
                learning_starts=min(1_000, args.timesteps // 2), gamma=0.98, seed=args.seed,
                verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    result = dict(task=args.task, module=args.module, timesteps=args.timesteps,
                  train_seconds=round(time.perf_counter() - start, 1),
                  eval_success=success_rate(model, env, args.eval_episodes, 10_000 + args.seed))
    print(result)
    return result


if __name__ == "__main__":
    main(tyro.cli(Args))
