"""The Fetch env's physics behind one seam: the state at rest at given joint positions, and one
control step of `n_substeps` substeps under one control. Either state exposes what the env reads
from it: `qpos`, `qvel` (float32) and `site_xpos` ((nsite, 3) float32, as MuJoCo computes it in
a step: the kinematics of the last substep's start).

Two backends (brax's word: `Env.backend`, `envs.create(backend=...)` picks a physics pipeline,
which is what this chooses; mujoco_playground's `impl` picks an implementation within MJX):

  mjx  MuJoCo MJX (JAX): `mjx.forward`, then `n_substeps` x `mjx.step`. The state is the
       `mjx.Data`. Fast on accelerators; every record made before the C backend existed.
  c    MuJoCo's C engine through `mujoco.batch.Batch` (many simulations on a thread pool,
       bit-identical to a loop at any thread count), called from inside the jitted program by
       `jax.pure_callback`. The state carries MuJoCo's `mjSTATE_INTEGRATION` rows (float64) as
       uint32 bits, so nothing is rounded and JAX needs no x64 mode.

A C simulation that MuJoCo finds unstable (it warns and resets that simulation) comes back as
NaN, so training stores the trial as diverged, as a NaN in MJX does.
"""

from __future__ import annotations

import os
import threading
from typing import Any, Protocol

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import batch as mj_batch
from mujoco import mjx

from . import linalg

BACKENDS = ("mjx", "c")
# Overrides the C backend's threads per host device (results do not depend on it).
THREADS_ENV = "CURIOUS_BENCH_PHYSICS_THREADS"


class Physics(Protocol):
    """What the env needs of its physics."""

    def init(self, qpos: jax.Array) -> Any:
        """The state at rest at `qpos`, with kinematics computed."""
        ...

    def step(self, state: Any, ctrl: jax.Array) -> Any:
        """`n_substeps` substeps under `ctrl`."""
        ...


def make(backend: str, model: mujoco.MjModel, n_substeps: int) -> Physics:
    """The physics of `model` on `backend` (one of `BACKENDS`)."""
    if backend == "mjx":
        return MjxPhysics(model, n_substeps)
    if backend == "c":
        return CPhysics(model, n_substeps)
    raise ValueError(f"unknown physics backend {backend!r}; known: {', '.join(BACKENDS)}")


class MjxPhysics:
    """MJX, as brax's MJX pipeline stepped it."""

    def __init__(self, model: mujoco.MjModel, n_substeps: int):
        self.sys = jax.tree.map(jnp.asarray, mjx.put_model(model))
        self.n_substeps = n_substeps

    def init(self, qpos: jax.Array) -> mjx.Data:
        with linalg.small_cholesky():
            data = mjx.make_data(self.sys).replace(qpos=qpos, qvel=jnp.zeros(self.sys.nv))
            return mjx.forward(self.sys, data)

    def step(self, data: mjx.Data, ctrl: jax.Array) -> mjx.Data:
        def substep(data, _):
            return mjx.step(self.sys, data.replace(ctrl=ctrl)), None

        with linalg.small_cholesky():
            return jax.lax.scan(substep, data, (), self.n_substeps)[0]


@struct.dataclass
class CState:
    """One C simulation: its state row as bits, and the fields the env reads, as float32."""

    rows: jax.Array  # (2 * nstate,) uint32: the float64 mjSTATE_INTEGRATION row
    qpos: jax.Array  # (nq,)
    qvel: jax.Array  # (nv,)
    site_xpos: jax.Array  # (nsite, 3)


def default_threads() -> int:
    """The C backend's threads per call: $CURIOUS_BENCH_PHYSICS_THREADS, else this process's
    cores shared among JAX's local devices (each device's calls run on a thread of their own)."""
    if os.environ.get(THREADS_ENV):
        return max(1, int(os.environ[THREADS_ENV]))
    return max(1, len(os.sched_getaffinity(0)) // max(1, jax.local_device_count()))


class CPhysics:
    """MuJoCo's C engine, stepped by `mujoco.batch.Batch` from inside jitted code.

    A `Batch` must not be used from two threads at once, so each calling thread (XLA runs each
    host device's callbacks on its own) gets its own, one per number of simulations.
    """

    def __init__(self, model: mujoco.MjModel, n_substeps: int, nthread: int | None = None):
        self.model = model
        self.n_substeps = n_substeps
        self.nthread = nthread or default_threads()
        self.nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION)
        self._batches: dict[tuple, mj_batch.Batch] = {}
        self._lock = threading.Lock()
        f32 = jnp.float32
        self._shapes = CState(
            rows=jax.ShapeDtypeStruct((2 * self.nstate,), jnp.uint32),
            qpos=jax.ShapeDtypeStruct((model.nq,), f32),
            qvel=jax.ShapeDtypeStruct((model.nv,), f32),
            site_xpos=jax.ShapeDtypeStruct((model.nsite, 3), f32))

    def init(self, qpos: jax.Array) -> CState:
        return self._call(self._init_host, qpos)

    def step(self, state: CState, ctrl: jax.Array) -> CState:
        return self._call(self._step_host, state.rows, ctrl)

    # ---- host side -----------------------------------------------------------------------------

    def _call(self, fn, *args) -> CState:
        def shaped(*arrays):
            lead = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
            flat = [np.broadcast_to(a, lead + a.shape[-1:]).reshape(-1, a.shape[-1])
                    for a in arrays]
            out = fn(*flat)
            return CState(*(np.reshape(x, lead + s.shape) for x, s in
                            zip(out, jax.tree.leaves(self._shapes))))

        return jax.pure_callback(shaped, self._shapes, *args, vmap_method="expand_dims")

    def _batch(self, nsim: int) -> mj_batch.Batch:
        key = (threading.get_ident(), nsim)
        with self._lock:
            if key not in self._batches:
                b = mj_batch.Batch(self.model, nsim, self.nthread)
                b.bind("site_xpos")  # an output bound after a call reads zero until the next
                self._batches[key] = b
            return self._batches[key]

    def _outputs(self, b: mj_batch.Batch, failed: np.ndarray | None = None) -> tuple:
        """The new state rows (as bits) and read fields; NaN where MuJoCo warned (it then
        resets the simulation: an unstable step) or raised."""
        bad = b.warning[:, :, 1].any(axis=1)
        if failed is not None:
            bad |= failed
        out = [np.array(b.state), np.array(b.bind("qpos"), np.float32),
               np.array(b.bind("qvel"), np.float32), np.array(b.bind("site_xpos"), np.float32)]
        for x in out:
            x[bad] = np.nan
        return (out[0].view(np.uint32), *out[1:])

    def _init_host(self, qpos: np.ndarray) -> tuple:
        b = self._batch(qpos.shape[0])
        b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        b.warning[...] = 0
        b.bind("qpos")[:] = qpos
        b.forward()
        return self._outputs(b)

    def _step_host(self, rows: np.ndarray, ctrl: np.ndarray) -> tuple:
        b = self._batch(rows.shape[0])
        b.state[:] = np.ascontiguousarray(rows).view(np.float64)
        b.warning[...] = 0
        b.bind("ctrl")[:] = ctrl
        try:
            b.step(nstep=self.n_substeps)
        except mj_batch.SimulationError:
            pass  # the failed simulations' status is set: NaN below
        return self._outputs(b, np.asarray(b.status) != 0)
