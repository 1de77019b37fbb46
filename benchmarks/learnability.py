"""Learnability of one cube module alone: evaluation success against env steps, resumable.

    python benchmarks/learnability.py --module push0 \
        --out leaderboard/benchmarks/learnability_push0.json

Trains `--agent` (default muvfa-random: with one module this is DDPG + HER) on a task variant
of the Modular Fetch Arm whose only module is `--module` (push0, pickplace0, stack0on1, ...;
the current task version's physics and goal spaces; `--table-goal-p 0.5` puts half of
Pick&Place's goals on the table, as FetchPickAndPlace does; `--original NAME` sets a task option
where this task departs from the original code to the original's value, for the fidelity
ablation), over `--seeds` vmapped seeds, one
jitted epoch at a time. The default budget is the original code's 19 workers: 38 episodes and 40
updates at batch 4 864 (19 x 256) per cycle, 50 cycles per epoch (95 000 env steps and 2 000
updates per epoch), with a replay buffer of 40 000 episodes, every episode of a 2 M-step run
(the original's buffers never filled; about 7.7 KB per episode of a 1-cube task).

After every epoch the record (`--out`, JSON) is rewritten and the whole training state is
checkpointed under `--work-dir`; rerunning the same command resumes from the last checkpoint
and extends the record, so a run can stop and go on later. `--epochs` may grow between runs;
the other arguments must stay the same (the checkpoint's metadata is checked).
`python benchmarks/learnability.py table --epoch 6 RECORD ...` prints the records' success at
one epoch as a markdown table (the fidelity ablation's).

Learner knobs for the learner-efficiency study (`--hidden`, `--actor-lr`, `--critic-lr`,
`--polyak`) change the agent's actor-critic hyperparameters; at their defaults they stay out of
the identity, so earlier records resume. `--stop-at X` ends the run (it can be resumed with more
`--epochs`) once the seeds' mean eval success has reached X in two epochs in a row (one
evaluation of 40 goals per seed is noisy; the second shows it held). The record holds, per epoch,
`env_steps`, `sample_updates` (updates x batch, per seed) and each seed's success, and once
`flops_per_sample_update` (XLA's count for one compiled update at the run's shapes, over the
batch). `python benchmarks/learnability.py study RECORD ...` writes the study's table: per
record, per seed, the sample-updates, env steps and wall time until success first reaches 0.5
and 0.9 (`>N`: not within the N of the run).

For a Pick&Place module the record also holds a lift probe after every epoch: `--lift-goals`
noise-free episodes per seed (a few seconds, counted in the epoch's wall time) on goals drawn
all in the air (table_goal_p 0, whatever the run
trains on), each goal's height above the resting cube and its success. A goal more than the
success radius above the resting height cannot be reached with the cube on the table, so
success on those goals shows grasping, which the run's mean success (half of it on the table)
does not. The probe uses its own key and leaves the training state as it was.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from learner_peak import update_cost  # noqa: E402  (XLA's FLOP count of one update)

from curious_bench import provenance, runtime, stats, tasks  # noqa: E402
from curious_bench.baselines import agents  # noqa: E402
from curious_bench.baselines import checkpoint as ckpt  # noqa: E402
from curious_bench.baselines import train as tr  # noqa: E402
from curious_bench.tasks import modules as mod  # noqa: E402
from curious_bench.tasks import scene  # noqa: E402
from curious_bench.tasks.config import ORIGINAL_SETTINGS  # noqa: E402

# Every single-module variant a learnability run can use: (module, cubes the scene needs).
_CHOICES = (mod.Module(mod.Kind.PUSH, 0), mod.Module(mod.Kind.PUSH, 1),
            mod.Module(mod.Kind.PICK_PLACE, 0), mod.Module(mod.Kind.PICK_PLACE, 1),
            mod.Module(mod.Kind.STACK, 0, 1), mod.Module(mod.Kind.STACK, 1, 0))
MODULES = {m.name: (m, max(m.cube, m.target) + 1) for m in _CHOICES}
# Arguments that define the run: a resumed run must use the same ones.
IDENTITY = ("module", "agent", "seeds", "n_envs", "cycles", "updates", "batch_size", "n_eval",
            "buffer_episodes", "table_goal_p", "original", "lift_goals", "hidden", "actor_lr",
            "critic_lr", "polyak")
_HP = agents.DDPGConfig()
# Options added after runs were recorded: at these values they stay out of the identity.
LATER_DEFAULTS = {"table_goal_p": 0.0, "original": [], "lift_goals": 100,
                  "hidden": list(_HP.hidden), "actor_lr": _HP.actor_lr,
                  "critic_lr": _HP.critic_lr, "polyak": _HP.polyak}
THRESHOLDS = (0.5, 0.9)  # the study table's success levels


def table(paths: list[pathlib.Path], epoch: int) -> str:
    """Markdown: one row per record, its eval success at `epoch` (the fidelity ablation's
    fixed budget), per seed and mean; a record short of `epoch` says how far it got."""
    rows = ["| module | task options | seeds | env steps/seed | success per seed | mean | "
            "lifted-goal success per seed |", "|---|---|---|---|---|---|---|"]
    for path in paths:
        r = json.loads(path.read_text())
        ident = r["identity"]
        options = ", ".join([f"original {o}" for o in ident.get("original", [])]
                            + ([f"table_goal_p {ident['table_goal_p']}"]
                               if "table_goal_p" in ident else [])) or "ours"
        head = f"| {ident['module']} | {options} | {ident['seeds']} |"
        if len(r["env_steps"]) < epoch:
            rows.append(f"{head} {r['env_steps'][-1] if r['env_steps'] else 0} (epoch "
                        f"{len(r['env_steps'])} of {epoch} so far) | | | |")
            continue
        success = r["success"][epoch - 1]
        probes = r.get("lift_probe", {}).get("epochs", [])
        probe = probes[epoch - 1] if len(probes) >= epoch else None
        lifted = " / ".join(f"{x:.2f}" for x in probe["success_lifted"]) if probe else "-"
        rows.append(f"{head} {r['env_steps'][epoch - 1]} | "
                    f"{' / '.join(f'{x:.2f}' for x in success)} | {np.mean(success):.2f} | "
                    f"{lifted} |")
    return "\n".join(rows)


def reached(record: dict, stop_at: float | None) -> bool:
    """`--stop-at`: the seeds' mean success at or above `stop_at` in the last two epochs."""
    means = [np.mean(s) for s in record["success"][-2:]]
    return stop_at is not None and len(means) == 2 and min(means) >= stop_at


def _when(curve, x, threshold: float, fmt) -> str:
    """x at the first epoch where `curve` reaches `threshold`, '>x[-1]' if never
    (`stats.time_to_competence`, the leaderboard's rule, on any x axis)."""
    time = stats.time_to_competence(np.asarray(curve)[:, None], x, threshold)
    return (">" if time.censored[0] else "") + fmt(float(time.steps[0]))


def _config(ident: dict) -> str:
    hidden = ident.get("hidden", LATER_DEFAULTS["hidden"])
    ratio = ident["updates"] * ident["batch_size"] / (ident["n_envs"] * 50)
    parts = [f"{len(hidden)} x {'/'.join(map(str, sorted(set(hidden))))}",
             f"batch {ident['batch_size']}", f"{ratio:g} su/step"]
    for name in ("actor_lr", "critic_lr", "polyak"):
        if name in ident:
            parts.append(f"{name} {ident[name]:g}")
    return ", ".join(parts)


PEAK_RECORD = (pathlib.Path(__file__).resolve().parents[1] / "leaderboard" / "benchmarks"
               / "learner_peak.json")


def _matmul_rate(path: pathlib.Path = PEAK_RECORD) -> str:
    """The fp32 matmul rate `learner_peak.py` measured, to read wall times against (2-core
    machines here differ by about 2x)."""
    if not path.exists():
        return "No matmul-rate record (`benchmarks/learner_peak.py`) to read the wall times by."
    r = json.loads(path.read_text())
    return (f"fp32 matmul at the 3 x 256 learner's shapes, batch {r['args']['batch']}: "
            f"{r['matmul']['flops_per_s'] / 1e9:.0f} GFLOP/s on {r['device']} "
            f"({r['date'][:10]}, `{r['command']}`).")


def study_table(paths: list[pathlib.Path], command: str = "") -> str:
    """Markdown: per record and seed, the sample-updates, env steps and wall time until its
    eval success first reaches each of THRESHOLDS (and the seeds' mean), censored at the run's
    end; with FLOPs per sample-update, the device and how far each run got."""
    sci = lambda v: f"{v:.3g}"  # noqa: E731
    kilo = lambda v: f"{v / 1000:.0f}k"  # noqa: E731
    secs = lambda v: f"{v:.0f}"  # noqa: E731
    rows = ["| config | MFLOP / sample-update | seed | " + " | ".join(
        f"to {t}: sample-updates / env steps / wall s" for t in THRESHOLDS)
        + " | run: sample-updates / env steps / wall s, final success |",
        "|---|---|---|" + "---|" * len(THRESHOLDS) + "---|"]
    devices = set()
    for path in paths:
        r = json.loads(path.read_text())
        ident = r["identity"]
        devices.add(r["device"])
        su = r.get("sample_updates") or [u * ident["batch_size"] for u in r["updates"]]
        success = np.asarray(r["success"])  # epochs x seeds
        if not len(su):
            rows.append(f"| {_config(ident)} | | | " + " | " * len(THRESHOLDS) + "no epoch yet |")
            continue
        flops = r.get("flops_per_sample_update")
        seeds = [(f"{s}", success[:, s]) for s in range(success.shape[1])]
        for label, curve in seeds + [("mean", success.mean(1))]:
            cells = []
            for t in THRESHOLDS:
                cells.append(" / ".join(_when(curve, x, t, f) for x, f in
                                        ((su, sci), (r["env_steps"], kilo), (r["wall_s"], secs))))
            run = (f"{sci(su[-1])} / {kilo(r['env_steps'][-1])} / {secs(r['wall_s'][-1])}, "
                   f"{curve[-1]:.2f}")
            rows.append(f"| {_config(ident)} ({path.stem}) | "
                        f"{'' if flops is None else f'{flops / 1e6:.2f}'} | {label} | "
                        + " | ".join(cells) + f" | {run} |")
    head = ["# Learner-efficiency study: Push(cube 0) alone", "",
            f"Generated by `{command}`." if command else "", "",
            "Each seed's eval success (40 goals per seed and epoch) against the sample-updates "
            "(updates x batch), env steps and wall time (all seeds vmapped in one program, "
            "compile excluded) of its run; `>N`: not reached within the run's N. `mean`: the "
            "seeds' mean success. su/step: sample-updates per env step.", "",
            "Devices: " + "; ".join(sorted(devices)) + ". " + _matmul_rate(), ""]
    return "\n".join(head + rows) + "\n"


def parse(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--module", default="push0", choices=sorted(MODULES))
    p.add_argument("--agent", default="muvfa-random")
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--epochs", type=int, default=13, help="total epochs (a resumed run goes on)")
    p.add_argument("--n-envs", type=int, default=38, help="episodes per cycle")
    p.add_argument("--cycles", type=int, default=50, help="cycles per epoch")
    p.add_argument("--updates", type=int, default=40, help="updates per cycle")
    p.add_argument("--batch-size", type=int, default=4864)
    p.add_argument("--n-eval", type=int, default=40, help="evaluation goals per epoch")
    p.add_argument("--buffer-episodes", type=int, default=40_000,
                   help="replay capacity in episodes (default: every episode of 2 M env steps)")
    p.add_argument("--table-goal-p", type=float, default=0.0,
                   help="share of Pick&Place goals on the table (FetchPickAndPlace: 0.5)")
    p.add_argument("--original", nargs="*", default=[], choices=sorted(ORIGINAL_SETTINGS),
                   help="task options set to the original code's value (the fidelity ablation: "
                        "one per row)")
    p.add_argument("--lift-goals", type=int, default=100,
                   help="all-air probe episodes per seed and epoch (Pick&Place modules)")
    p.add_argument("--hidden", type=int, nargs="+", default=list(_HP.hidden),
                   help="hidden layer widths of actor and critic")
    p.add_argument("--actor-lr", type=float, default=_HP.actor_lr)
    p.add_argument("--critic-lr", type=float, default=_HP.critic_lr)
    p.add_argument("--polyak", type=float, default=_HP.polyak,
                   help="target <- polyak * target + (1 - polyak) * main, once per cycle")
    p.add_argument("--stop-at", type=float, default=None,
                   help="stop once the seeds' mean eval success reaches this in two epochs in a "
                        "row (not part of the identity: rerun with more --epochs to go on)")
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument("--work-dir", type=pathlib.Path, default=None,
                   help="checkpoints (default: results/learnability/<out stem>)")
    args = p.parse_args(argv)
    for name in ("seeds", "epochs", "n_envs", "cycles", "updates", "batch_size", "n_eval",
                 "buffer_episodes", "lift_goals"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if min(args.hidden) < 1:
        p.error(f"--hidden widths must be >= 1, got {args.hidden}")
    if args.actor_lr <= 0 or args.critic_lr <= 0:
        p.error("--actor-lr and --critic-lr must be > 0")
    if not 0.0 <= args.polyak < 1.0:
        p.error(f"--polyak must be in [0, 1), got {args.polyak}")
    if args.stop_at is not None and not 0.0 < args.stop_at <= 1.0:
        p.error(f"--stop-at must be in (0, 1], got {args.stop_at}")
    if not 0.0 <= args.table_goal_p <= 1.0:
        p.error(f"--table-goal-p must be in [0, 1], got {args.table_goal_p}")
    if args.table_goal_p and not args.module.startswith("pickplace"):
        p.error(f"--table-goal-p applies to Pick&Place modules, not {args.module}")
    if args.work_dir is None:
        args.work_dir = pathlib.Path("results/learnability") / args.out.stem
    return args


def task_for(module_name: str, table_goal_p: float = 0.0, original=()) -> tasks.TaskConfig:
    module, n_cubes = MODULES[module_name]
    return tasks.TaskConfig(n_cubes=n_cubes, modules=(module,), table_goal_p=table_goal_p,
                            **{name: ORIGINAL_SETTINGS[name] for name in original})


def agent_for(args) -> agents.Agent:
    """`--agent` with the learner knobs of the command line."""
    agent = agents.get(args.agent)
    hp = dataclasses.replace(agent.ddpg, hidden=tuple(args.hidden), actor_lr=args.actor_lr,
                             critic_lr=args.critic_lr, polyak=args.polyak)
    return dataclasses.replace(agent, ddpg=hp)


def identity(args) -> dict:
    """The arguments a resumed run must share (an option at its default is left out, so runs
    recorded before the option existed still resume)."""
    out = {name: getattr(args, name) for name in IDENTITY}
    out["original"] = sorted(set(out["original"]))
    for name, default in LATER_DEFAULTS.items():
        if out[name] == default:
            del out[name]
    return out


def lift_probe(args, trainer):
    """jit((learner, key) -> (seeds, goals) goal heights above rest and successes), on the
    module's goal space with every goal in the air; None for modules without table goals."""
    module, _ = MODULES[args.module]
    if not mod.kind_spec(module.kind).table_goals:
        return None
    air_env = tasks.make(task_for(args.module, 0.0, args.original))
    index = jnp.zeros((args.lift_goals,), jnp.int32)

    def probe(learner, key):
        episodes, success = tr.rollouts(air_env, learner, trainer.learner, key, index,
                                        noisy=False)
        return episodes.goals[:, -1, 0, 2] - scene.CUBE_REST_Z, success

    return jax.jit(jax.vmap(probe))


def probe_record(heights, success) -> dict:
    """Per seed: success on goals above the success radius (a lift needed), and on all goals."""
    lifted = heights > mod.EPSILON
    return {"lifted_goals": lifted.sum(1).tolist(),
            "success_lifted": ((success * lifted).sum(1) / np.maximum(lifted.sum(1), 1)).tolist(),
            "success_all_air": success.mean(1).tolist()}


def fresh_record(args, task, config) -> dict:
    return {"command": "python " + " ".join(["benchmarks/learnability.py", *sys.argv[1:]]),
            "identity": identity(args), "task": repr(task), "train_config": repr(config),
            "physics": dataclasses.asdict(task.physics), "device": provenance.device_description(),
            "versions": provenance.library_versions(), "sessions": [],
            "env_steps": [], "updates": [], "sample_updates": [], "success": [], "wall_s": []}


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["table"]:  # table --epoch E RECORD ...
        p = argparse.ArgumentParser(prog="learnability.py table",
                                    description="markdown table of records at one epoch")
        p.add_argument("--epoch", type=int, required=True)
        p.add_argument("records", type=pathlib.Path, nargs="+")
        t = p.parse_args(argv[1:])
        print(table(t.records, t.epoch))
        return
    if argv[:1] == ["study"]:  # study [--out FILE] RECORD ...
        p = argparse.ArgumentParser(prog="learnability.py study",
                                    description="the learner-efficiency study's table")
        p.add_argument("--out", type=pathlib.Path, default=None, help="markdown file to write")
        p.add_argument("records", type=pathlib.Path, nargs="+")
        t = p.parse_args(argv[1:])
        text = study_table(t.records, command="python benchmarks/learnability.py "
                           + " ".join(argv))
        if t.out is not None:
            t.out.write_text(text)
        print(text)
        return
    args = parse(argv)
    runtime.enable_compile_cache()
    task = task_for(args.module, args.table_goal_p, args.original)
    config = tr.TrainConfig(n_envs=args.n_envs, n_epochs=args.epochs,
                            cycles_per_epoch=args.cycles, n_updates=args.updates,
                            batch_size=args.batch_size, buffer_episodes=args.buffer_episodes,
                            n_eval=args.n_eval)
    previous = json.loads(args.out.read_text()) if args.out.exists() else None
    if previous is not None and previous.get("identity") != identity(args):
        # Checked before restoring: another --seeds or --buffer-episodes would otherwise fail
        # inside the restore as a mismatching checkpoint.
        sys.exit(f"error: {args.out} records a run with other arguments {previous['identity']}"
                 "; use another --out and --work-dir, or the same arguments")
    if previous is not None and previous["env_steps"] and (
            len(previous["env_steps"]) >= args.epochs or reached(previous, args.stop_at)):
        print(f"{args.out} already has {len(previous['env_steps'])} epochs (mean success "
              f"{np.mean(previous['success'][-1]):.2f}): nothing to do", flush=True)
        return
    if previous is not None and previous["env_steps"] and ckpt.latest_step(args.work_dir) is None:
        # Starting afresh would overwrite the recorded epochs (checkpoints are not committed).
        sys.exit(f"error: {args.out} records {len(previous['env_steps'])} epochs but "
                 f"{args.work_dir} holds no checkpoint to resume them from; use another --out")
    trainer = tr.make_train(tasks.make(task), config, agent_for(args))
    state = jax.jit(jax.vmap(trainer.init))(jax.random.split(jax.random.key(0), args.seeds))
    record = fresh_record(args, task, config)
    if ckpt.latest_step(args.work_dir) is not None:
        state, meta = ckpt.restore(args.work_dir, state)
        if meta["record"]["identity"] != identity(args):
            sys.exit(f"error: {args.work_dir} holds a run with other arguments "
                     f"{meta['record']['identity']}; use another --work-dir or the same arguments")
        record = meta["record"]
        print(f"resumed from epoch {len(record['env_steps'])} in {args.work_dir}", flush=True)
    done = len(record["env_steps"])
    session = {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
               "device": provenance.device_description(), "versions": provenance.library_versions(),
               "from_epoch": done}
    start = time.perf_counter()
    epoch = jax.jit(jax.vmap(lambda s: trainer.run(s, 1))).lower(state).compile()
    probe = lift_probe(args, trainer)
    if probe is not None:
        probe = probe.lower(state.learner, jax.random.split(jax.random.key(1), args.seeds)
                            ).compile()
    session["compile_s"] = round(time.perf_counter() - start, 1)
    if "flops_per_sample_update" not in record:  # outside the timed epochs
        record["flops_per_sample_update"] = update_cost(trainer.env, trainer.agent.ddpg,
                                                        args.batch_size)
    record["sessions"].append(session)
    wall_before = record["wall_s"][-1] if record["wall_s"] else 0.0

    def run_probe():
        # A key per epoch, apart from training's: the probe never changes what is trained.
        keys = jax.random.split(jax.random.fold_in(jax.random.key(1), len(record["env_steps"])),
                                args.seeds)
        heights, success = (np.asarray(x) for x in probe(state.learner, keys))
        return probe_record(heights, success)

    if probe is not None:
        lift = record.setdefault("lift_probe", {"min_height_m": mod.EPSILON,
                                                "goals_per_seed": args.lift_goals, "epochs": []})
        if done and len(lift["epochs"]) < done:  # a run recorded before the probe existed
            lift["epochs"] += [None] * (done - 1 - len(lift["epochs"])) + [run_probe()]
    start = time.perf_counter()
    for _ in range(done, args.epochs):
        state, records = jax.block_until_ready(epoch(state))
        record["env_steps"].append(int(np.asarray(records["env_steps"])[0, 0]))
        record["updates"].append(len(record["env_steps"]) * args.cycles * args.updates)
        record["sample_updates"] = [u * args.batch_size for u in record["updates"]]
        record["success"].append(np.asarray(records["eval_success_mean"])[:, 0].tolist())
        record["wall_s"].append(round(wall_before + time.perf_counter() - start, 1))
        lifted = ""
        if probe is not None:
            record["lift_probe"]["epochs"].append(run_probe())
            lifted = (", lifted-goal success "
                      f"{np.round(record['lift_probe']['epochs'][-1]['success_lifted'], 2)}")
        print(f"epoch {len(record['env_steps'])}/{args.epochs}: {record['env_steps'][-1]:>9} env "
              f"steps/seed, success per seed {np.round(record['success'][-1], 2)}"
              f"{lifted}, {record['wall_s'][-1]:.0f} s", flush=True)
        ckpt.save(args.work_dir, state, {"record": record}, keep=2)  # state first, then record
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_suffix(".tmp")
        tmp.write_text(json.dumps(record, indent=1) + "\n")
        tmp.replace(args.out)
        if reached(record, args.stop_at):
            print(f"stopped: mean success >= {args.stop_at} in the last two epochs (rerun "
                  "with more --epochs to go on)", flush=True)
            break


if __name__ == "__main__":
    main()
