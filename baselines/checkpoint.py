"""Checkpoints of a whole training state with orbax-checkpoint, for resuming unfinished trials.

  save(directory, state, metadata=None, step=None, keep=3) -> step
  restore(directory, like_state, step=None) -> (state, metadata)   # step None: the latest
  latest_step(directory) -> int | None;  all_steps(directory) -> list[int]
  prune(directory, keep=1);  delete(directory, step)

`state` is any pytree of arrays: a `train.TrainState` (parameters, optimiser states, normaliser,
replay buffer, selector state, PRNG keys, epoch counter), vmapped over seeds or not. Typed PRNG
keys are stored as their raw `key_data` and re-wrapped with the key implementation of the
matching leaf of `like_state`; static pytree metadata (e.g. the learner's goal layout) is not
stored but taken from `like_state`, which fixes structure, shapes and dtypes (build it with
`trainer.init`, vmapped the same way). The arrays are saved as a nested dict keyed by their
pytree path, next to a JSON item holding the caller's metadata and the saved structure, so a
checkpoint whose structure does not match `like_state` fails with a `CheckpointError` naming the
first differing paths instead of restoring garbage.

Atomicity: orbax writes each step into a temporary directory and renames it into place only
once every item is written (synchronous saves here), and `latest_step` lists finalised steps
only, so a crash mid-save leaves the previous latest checkpoint as the latest; the temporary
directory such a crash leaves is deleted by the next `save`. At most `keep` steps are kept (the
oldest are deleted after a successful save). Step defaults to the state's `epoch` counter.
"""

from __future__ import annotations

import json
import pathlib
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp

from curious_bench.core.errors import UserError

_STATE, _META = "state", "metadata"


class CheckpointError(UserError):
    """A missing, unreadable or mismatching checkpoint."""


class CheckpointUnreadable(CheckpointError):
    """A checkpoint step whose files are damaged (e.g. a disk or a copy failed under it)."""


# ---- pytree <-> named arrays ---------------------------------------------------------------

def _name(entry) -> str:
    for attr in ("name", "key", "idx"):  # GetAttrKey, DictKey / FlattenedIndexKey, SequenceKey
        if hasattr(entry, attr):
            return str(getattr(entry, attr))
    raise TypeError(f"unsupported pytree path entry {entry!r}")


def _is_key(x) -> bool:
    return jnp.issubdtype(x.dtype, jax.dtypes.prng_key)


def _named_leaves(tree) -> dict[str, Any]:
    """{'learner/actor/params/...': array}, typed PRNG keys as their raw key data."""
    named = {}
    for path, leaf in jax.tree_util.tree_flatten_with_path(tree)[0]:
        name = "/".join(_name(entry) for entry in path)
        if name in named or not name:
            raise ValueError(f"pytree path {name!r} is not unique")
        named[name] = jax.random.key_data(leaf) if _is_key(leaf) else jnp.asarray(leaf)
    return named


def _nest(named: dict[str, Any]) -> dict:
    nested: dict = {}
    for name, value in named.items():
        *parents, last = name.split("/")
        node = nested
        for part in parents:
            node = node.setdefault(part, {})
        node[last] = value
    return nested


def _lookup(nested: dict, name: str):
    for part in name.split("/"):
        nested = nested[part]
    return nested


def _structure(named: dict[str, Any]) -> dict[str, list]:
    return {name: [list(x.shape), str(x.dtype)] for name, x in named.items()}


def _check_structure(saved: dict, expected: dict, where: str) -> None:
    problems = [f"missing {n}" for n in expected if n not in saved]
    problems += [f"unexpected {n}" for n in saved if n not in expected]
    problems += [f"{n}: saved shape/dtype {saved[n]}, expected {expected[n]}"
                 for n in expected if n in saved and saved[n] != expected[n]]
    if problems:
        more = f" (+{len(problems) - 3} more)" if len(problems) > 3 else ""
        raise CheckpointError(f"checkpoint {where} does not match the state to restore into: "
                              f"{'; '.join(problems[:3])}{more}")


# ---- orbax ---------------------------------------------------------------------------------

def _manager(directory, keep: int | None = None, read_only: bool = False):
    # Readers open with create=False and no max_to_keep, so they never write or delete.
    # Writers delete the temporary directories that a killed save left behind.
    options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=not read_only,
                                           enable_async_checkpointing=False,
                                           cleanup_tmp_directories=not read_only)
    return ocp.CheckpointManager(pathlib.Path(directory).absolute(), options=options,
                                 item_names=(_STATE, _META))


def _epoch_step(state) -> int:
    epochs = np.asarray(getattr(state, "epoch", None))
    if epochs.dtype == object or epochs.size == 0:
        raise ValueError("state has no `epoch` counter: pass step= explicitly")
    if epochs.min() != epochs.max():
        raise ValueError(f"vmapped seeds are at different epochs {epochs.tolist()}: pass step=")
    return int(epochs.max())


def save(directory, state, metadata: dict | None = None, *, step: int | None = None,
         keep: int = 3) -> int:
    """Write `state` (and JSON-able `metadata`) as checkpoint `step` of `directory`; returns the
    step. Blocks until the checkpoint is finalised. Keeps the newest `keep` checkpoints."""
    if keep < 1:
        raise ValueError(f"keep must be >= 1, got {keep}")
    step = _epoch_step(state) if step is None else int(step)
    named = _named_leaves(state)
    meta = {"user": metadata or {}, "structure": _structure(named)}
    try:
        json.dumps(meta)
    except TypeError as err:
        raise ValueError(f"checkpoint metadata must be JSON-serialisable: {err}") from None
    with _manager(directory, keep) as manager:
        if step in manager.all_steps():
            raise CheckpointError(f"checkpoint step {step} already exists in {directory}")
        manager.save(step, args=ocp.args.Composite(**{
            _STATE: ocp.args.StandardSave(_nest(named)), _META: ocp.args.JsonSave(meta)}))
        manager.wait_until_finished()
    return step


def all_steps(directory) -> list[int]:
    """Finalised checkpoint steps of `directory`, oldest first ([] if there is none)."""
    if not pathlib.Path(directory).is_dir():
        return []
    with _manager(directory, read_only=True) as manager:
        return sorted(manager.all_steps())


def delete(directory, step: int) -> None:
    """Delete checkpoint `step` of `directory` (e.g. one found unreadable)."""
    with _manager(directory) as manager:
        if step not in manager.all_steps():
            raise CheckpointError(f"no checkpoint step {step} in {directory}")
        manager.delete(step)


def prune(directory, keep: int = 1) -> list[int]:
    """Delete all but the newest `keep` checkpoints of `directory`; returns the steps kept."""
    if keep < 1:
        raise ValueError(f"keep must be >= 1, got {keep}")
    steps = all_steps(directory)
    for step in steps[:-keep]:
        delete(directory, step)
    return steps[-keep:]


def latest_step(directory) -> int | None:
    """The newest finalised checkpoint of `directory`, or None."""
    steps = all_steps(directory)
    return steps[-1] if steps else None


def restore(directory, like_state, step: int | None = None):
    """(state, metadata) from checkpoint `step` (default: the latest) of `directory`, with the
    structure, static fields and key implementations of `like_state`."""
    steps = all_steps(directory)
    if not steps:
        raise CheckpointError(f"no checkpoint in {directory}")
    step = steps[-1] if step is None else int(step)
    if step not in steps:
        raise CheckpointError(f"no checkpoint step {step} in {directory}; steps: {steps}")
    where = f"{directory} step {step}"
    like_named = _named_leaves(like_state)
    with _manager(directory, read_only=True) as manager:
        meta = _read(manager, step, ocp.args.Composite(**{_META: ocp.args.JsonRestore()}),
                     where)[_META]
        _check_structure(meta.get("structure", {}), _structure(like_named), where)
        target = _nest(like_named)
        saved = _read(manager, step, ocp.args.Composite(**{
            _STATE: ocp.args.StandardRestore(target)}), where)[_STATE]
    flat, treedef = jax.tree_util.tree_flatten_with_path(like_state)
    leaves = []
    for path, like in flat:
        value = _placed_like(_lookup(saved, "/".join(_name(entry) for entry in path)), like)
        leaves.append(jax.random.wrap_key_data(value, impl=jax.random.key_impl(like))
                      if _is_key(like) else value)
    return jax.tree_util.tree_unflatten(treedef, leaves), meta["user"]


def _placed_like(value, like) -> jax.Array:
    """`value` placed as `like` is. Orbax returns arrays committed to a device; a jitted
    function lowers committed arguments with their sharding, so a restored state would compile
    a program of its own (no persistent-cache hit) where a fresh, uncommitted state does not."""
    if getattr(like, "committed", False):
        return jax.device_put(value, like.sharding)
    return jnp.asarray(np.asarray(value))


def _read(manager, step: int, args, where: str):
    try:
        return manager.restore(step, args=args)
    except CheckpointError:
        raise
    except Exception as err:  # orbax/tensorstore raise many types for damaged files
        raise CheckpointUnreadable(f"checkpoint {where} is unreadable "
                              f"({type(err).__name__}: {err})") from err
