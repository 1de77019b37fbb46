"""Re-derive the legacy learnability records (JSON files written by the old training driver of
`benchmarks/learnability.py`, since removed) into a results store, so that `curious-bench
leaderboard` and `curious-bench learnability` read them like any run's.

    python tools/import_legacy_records.py --out leaderboard/legacy/learnability/records.sqlite \
        leaderboard/legacy/learnability/*.json \
        leaderboard/legacy/learnability/learner_efficiency/*.json

Each JSON record is one group of vmapped seeds; it becomes protocol `legacy-<file stem>` v1
(its own protocol, so records that share a task and budget but not a learner never share a
row), task the registered single-module task whose config is the record's (the fidelity
ablation's variants, with an option set to the original's value, get that task id with
`+original(<option>)`), agent the record's, one finished trial per seed. The trial's config
keeps the record's identity and command, and says how its seeds were derived
(`jax.random.split(jax.random.key(0), n)[seed]`, not the runner's `PRNGKey(seed)`), so the same
seed number of a legacy trial and of a runner trial are different runs. Per epoch: env steps,
wall time (the record's: compile excluded, unlike the runner's), eval success, and in the
metrics the sample-updates and, for Pick&Place, the lift probe's success on goals in the air.
Rerunning adds nothing (trial ids are hashes of the configs; ended trials are never rewritten).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import re

from curious_bench import protocol, store, tasks
from curious_bench.baselines import agents, train
from curious_bench.core.identity import identity_repr, type_name
from curious_bench.tasks.config import ORIGINAL_SETTINGS

SEED_DERIVATION = "jax.random.split(jax.random.key(0), n_seeds)[seed]"
LEGACY_PREFIX = "legacy-"


def train_config(text: str) -> train.TrainConfig:
    """'TrainConfig(n_envs=38, ...)' (the record's repr) -> the TrainConfig."""
    fields = dict(re.findall(r"(\w+)=([-\d.e]+)", text))
    return train.TrainConfig(**{k: int(v) for k, v in fields.items()})


# TaskConfig fields added after the legacy records were made: their reprs never held them.
AFTER_RECORDS = ("backend",)


def record_repr(config) -> str:
    """`repr(config)` as the legacy records wrote it: every field of their time."""
    fields = ", ".join(f"{f.name}={getattr(config, f.name)!r}" for f in dataclasses.fields(config)
                       if f.repr and f.name not in AFTER_RECORDS)
    return f"{type_name(config)}({fields})"


def task_id(record: dict) -> str:
    """The registered task whose config repr is the record's, with the ablation's options."""
    by_repr = {}  # a record holds the repr of its time: fields added later are not in it
    for t in tasks.list_tasks():
        if t.startswith("ModularFetch") and t.endswith(f"-v{tasks.LATEST_VERSION}"):
            config = tasks.task_config(t)
            by_repr.update({record_repr(config): t, identity_repr(config): t})
    options = record["identity"].get("original", [])
    if not options:
        return by_repr[record["task"]]
    base = tasks.task_config(tasks.fetch_id("Push0"))  # the ablation ran on Push(cube 0)
    variant = dataclasses.replace(base, **{o: ORIGINAL_SETTINGS[o] for o in options})
    if record["task"] not in (record_repr(variant), identity_repr(variant)):
        raise ValueError(f"{record['command']}: its task is no registered task with the "
                         f"original's {options}")
    return f"{by_repr[record_repr(base)]}+original({','.join(options)})"


def rows(path: pathlib.Path, root: pathlib.Path) -> tuple[list[dict], list[dict]]:
    """(trial rows, epoch rows) of one legacy record."""
    r = json.loads(path.read_text())
    ident, budget = r["identity"], train_config(r["train_config"])
    n_epochs, n_seeds = len(r["env_steps"]), int(ident["seeds"])
    hidden = ident.get("hidden", list(agents.ActorCriticConfig().hidden))  # absent: the default
    config = {"task": {"id": task_id(r), "config": r["task"]},
              "agent": {"name": ident["agent"], "hidden": hidden},
              "train": protocol.jsonable(budget),
              "protocol": {"name": LEGACY_PREFIX + path.stem, "version": 1},
              "legacy": {"record": str(path.relative_to(root)), "command": r["command"],
                         "identity": ident, "seed_derivation": SEED_DERIVATION,
                         "flops_per_sample_update": r.get("flops_per_sample_update")}}
    cell = protocol.digest(config)
    su_per_epoch = budget.cycles_per_epoch * budget.n_updates * budget.batch_size
    sample_updates = r.get("sample_updates") or [su_per_epoch * (e + 1) for e in range(n_epochs)]
    probes = r.get("lift_probe", {}).get("epochs", [])
    trials, epochs = [], []
    for seed in range(n_seeds):
        tid = protocol.digest({**config, "seed": seed})
        trials.append(dict(
            trial_id=tid, cell_id=cell, protocol=config["protocol"]["name"], protocol_version=1,
            task=config["task"]["id"], agent=ident["agent"], seed=seed, status="finished",
            config_json=json.dumps({**config, "seed": seed}, sort_keys=True),
            versions_json=json.dumps(r["versions"]), device=r["device"],
            module_names_json=json.dumps([ident["module"]]), achievable_json="[true]",
            n_epochs=n_epochs, wall_time=r["wall_s"][-1],
            compile_time=sum(s.get("compile_s", 0.0) for s in r["sessions"]),
            env_steps=r["env_steps"][-1]))
        for e in range(n_epochs):
            metrics = {"sample_updates": sample_updates[e]}
            if e < len(probes) and probes[e] is not None:
                metrics["lift_probe_success"] = probes[e]["success_lifted"][seed]
            success = r["success"][e][seed]
            epochs.append(dict(trial_id=tid, epoch=e + 1, env_steps=r["env_steps"][e],
                               wall_time=r["wall_s"][e], eval_success_mean=success,
                               eval_success_json=json.dumps([success]),
                               metrics_json=store.scalars_json(metrics)))
    return trials, epochs


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("records", nargs="+", type=pathlib.Path)
    p.add_argument("--out", type=pathlib.Path, required=True, help="the store (created)")
    args = p.parse_args(argv)
    root = pathlib.Path(__file__).resolve().parents[1]
    with store.Store(args.out) as s:
        for path in args.records:
            kept = s.write_results(*rows(path.resolve(), root))
            print(f"{path}: {'already in the store' if kept else 'imported'}")
        print(f"{s.count('trials')} trials, {s.count('epochs')} epoch records in {args.out}")


if __name__ == "__main__":
    main()
