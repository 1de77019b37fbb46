"""Env throughput of the Modular Fetch Arm on MJX, against MuJoCo's C engine and Gymnasium Fetch.

    python benchmarks/env_throughput.py --out leaderboard/benchmarks/env_throughput.json

One invocation measures, each in its own child process (a fresh JAX runtime, its own XLA device
count, and a timeout so that a hung measurement is recorded, killed and skipped):

  1. env steps/s of `--task` under jit(vmap(env.step)), K steps per dispatch in a lax.scan with
     random actions, at each `--batch-sizes`, on 1 host device and on `--devices` N host devices
     (XLA_FLAGS=--xla_force_host_platform_device_count=N, the batch sharded with jax.shard_map);
     plus trace+compile time of the K-step program;
  2. the distractor cost: steps/s at `--distractor-batch` for `--distractor-tasks`, as ratios to
     the first (0 distractors), on N devices; the default list ends with the paper task at the
     frozen -v1 physics (0.005 s x 8 substeps), for the physics versions' ratio in the same run;
  3. reference 1: the same MJCF stepped by MuJoCo's C engine (mujoco.rollout) at the same control
     period, on 1 and 2 threads;
  4. reference 2: Gymnasium-Robotics FetchPickAndPlace-v4 (benchmarks/fetch_reference.py) in its
     own venv (`--fetch-python`; see benchmarks/requirements-fetch-reference.txt).

It writes the JSON to `--out` after every measurement (so a stopped run keeps what it measured),
and a Markdown summary next to it (same name, .md).

Measurement notes. The env is stepped without resets (env.step never resets; episodes only
truncate, which the benchmark ignores), so this is the physics + observation + reward cost of a
step. Steady-state rate = batch * K * dispatches / wall time, median of `--repeats` repeats, after
`--warmup` untimed dispatches. The JAX persistent compilation cache is off unless
`--jax-cache-dir` is given (a cache hit would make the compile times meaningless).
"""

from __future__ import annotations

import dataclasses
import datetime
import importlib.metadata
import json
import math
import os
import pathlib
import platform
import shlex
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from typing import Literal

import tyro

from curious_bench import provenance

REPO = pathlib.Path(__file__).resolve().parents[1]
DEFAULT_FETCH_PYTHON = REPO / ".venv-fetchref" / "bin" / "python"
DEVICE_FLAG = "--xla_force_host_platform_device_count"
VERSION_PACKAGES = ("jax", "jaxlib", "mujoco", "mujoco-mjx", "brax", "numpy", "flax")


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _log(msg: str) -> None:
    print(msg, flush=True)


# ================================================================================================
# Worker side: one measurement per process.
# ================================================================================================

def _set_device_count(n: int) -> None:
    """Must run before jax is imported."""
    flags = [f for f in os.environ.get("XLA_FLAGS", "").split() if not f.startswith(DEVICE_FLAG)]
    os.environ["XLA_FLAGS"] = " ".join(flags + [f"{DEVICE_FLAG}={n}"])


def _configure_jax(cache_dir: str | None):
    import jax

    if cache_dir:
        jax.config.update("jax_compilation_cache_dir", cache_dir)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    else:
        jax.config.update("jax_enable_compilation_cache", False)
    return jax


def _device_info(jax) -> dict:
    devs = jax.devices()
    return {"platform": devs[0].platform, "device_kind": devs[0].device_kind,
            "device_count": len(devs), "backend": jax.default_backend()}


def _sharding(jax, n_devices: int):
    """The batch sharding over `n_devices` host devices (None for one device)."""
    if n_devices == 1:
        return None
    import numpy as np
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    devices = jax.devices()
    if len(devices) < n_devices:
        raise RuntimeError(f"asked for {n_devices} devices, jax has {len(devices)} ({devices})")
    return NamedSharding(Mesh(np.array(devices[:n_devices]), ("envs",)), PartitionSpec("envs"))


def _k_step_program(jax, env, sharding, scan_steps: int, state):
    """A jitted (packed, keys) -> (packed, keys): `scan_steps` random-action steps of every env.

    `packed` is the batched state's list of non-empty leaves (`pack(state)`). The zero-size
    leaves (e.g. mocap_pos of a model without mocap bodies) are rebuilt inside the program:
    a compiled shard_map returns them replicated, and feeding them back in would then fail the
    executable's input-sharding check. keys holds one PRNG key per device, (n_devices, 2); each
    shard draws its own actions.
    """
    import jax.numpy as jnp

    leaves, treedef = jax.tree.flatten(state)
    empty = [leaf.size == 0 for leaf in leaves]
    templates = [(leaf.shape[1:], leaf.dtype) for leaf in leaves]

    def pack(st):
        return [leaf for leaf, e in zip(jax.tree.leaves(st), empty) if not e]

    def unpack(packed):
        batch = packed[0].shape[0]
        it = iter(packed)
        return jax.tree.unflatten(treedef, [jnp.zeros((batch, *shape), dtype) if e else next(it)
                                            for e, (shape, dtype) in zip(empty, templates)])

    vstep = jax.vmap(env.step)

    def local(packed, keys):
        st = unpack(packed)
        batch = st.obs.shape[0]
        key, sub = jax.random.split(keys[0])

        def body(s, k):
            a = jax.random.uniform(k, (batch, env.action_size), minval=-1.0, maxval=1.0)
            return vstep(s, a), None

        st, _ = jax.lax.scan(body, st, jax.random.split(sub, scan_steps))
        return pack(st), jnp.expand_dims(key, 0)

    if sharding is None:
        return jax.jit(local, donate_argnums=(0, 1)), pack
    spec = sharding.spec
    # check_vma=False: MJX's solver has lax.cond branches whose outputs mix per-shard and
    # replicated values, which the varying-manual-axes type check rejects. Each shard's program
    # is purely local (no collectives), so the check has nothing to protect here.
    program = jax.jit(jax.shard_map(local, mesh=sharding.mesh, in_specs=(spec, spec),
                                    out_specs=(spec, spec), check_vma=False),
                      donate_argnums=(0, 1))
    return program, pack


def measure_jax(spec: dict) -> dict:
    jax = _configure_jax(spec.get("jax_cache_dir"))
    import numpy as np

    from curious_bench import tasks

    task, batch, n_dev, k = spec["task"], spec["batch"], spec["devices"], spec["scan_steps"]
    tag = f"[jax {task} devices={n_dev} batch={batch} K={k}]"
    out = {"kind": "jax", "task": task, "batch": batch, "devices": n_dev, "scan_steps": k,
           "device": _device_info(jax), "xla_flags": os.environ.get("XLA_FLAGS", ""),
           "compilation_cache": spec.get("jax_cache_dir") or "off"}
    if batch % n_dev:
        out.update(status="skipped", reason=f"batch {batch} is not divisible by {n_dev} devices")
        _log(f"{tag} skipped: {out['reason']}")
        return out

    t0 = time.perf_counter()
    env = tasks.make(task)
    out["env_build_s"] = time.perf_counter() - t0
    sharding = _sharding(jax, n_dev)

    key = jax.random.PRNGKey(spec["seed"])
    reset_key, run_key = jax.random.split(key)
    reset_keys = jax.random.split(reset_key, batch)
    keys = jax.random.split(run_key, n_dev)
    reset = jax.jit(jax.vmap(env.reset),
                    **({"out_shardings": sharding} if sharding is not None else {}))
    if sharding is not None:
        reset_keys = jax.device_put(reset_keys, sharding)
        keys = jax.device_put(keys, sharding)

    _log(f"{tag} compiling reset ...")
    t0 = time.perf_counter()
    state = jax.block_until_ready(reset(reset_keys))
    out["reset_first_call_s"] = time.perf_counter() - t0
    program, pack = _k_step_program(jax, env, sharding, k, state)
    state = pack(state)

    _log(f"{tag} tracing + compiling the {k}-step program ...")
    t0 = time.perf_counter()
    lowered = program.lower(state, keys)
    t1 = time.perf_counter()
    compiled = lowered.compile()
    t2 = time.perf_counter()
    out.update(trace_s=t1 - t0, compile_s=t2 - t1, trace_compile_s=t2 - t0)
    _log(f"{tag} traced in {t1 - t0:.1f} s, compiled in {t2 - t1:.1f} s")

    def dispatch(n: int) -> float:
        nonlocal state, keys
        t = time.perf_counter()
        for _ in range(n):
            state, keys = compiled(state, keys)
        jax.block_until_ready((state, keys))
        return time.perf_counter() - t

    out["first_call_s"] = dispatch(1)
    warm = [dispatch(1) for _ in range(max(1, spec["warmup"]))]
    t_dispatch = warm[-1]
    out["warmup_dispatch_s"] = warm
    out["first_call_minus_steady_s"] = out["first_call_s"] - t_dispatch
    if spec.get("steps"):
        n_dispatch = max(1, math.ceil(spec["steps"] / k))
    else:
        n_dispatch = max(1, math.ceil(spec["min_time"] / max(t_dispatch, 1e-9)))
    _log(f"{tag} first call {out['first_call_s']:.2f} s, steady dispatch {t_dispatch:.3f} s; "
         f"timing {spec['repeats']} x {n_dispatch} dispatches")

    rates, times = [], []
    for r in range(spec["repeats"]):
        dt = dispatch(n_dispatch)
        times.append(dt)
        rates.append(batch * k * n_dispatch / dt)
        _log(f"{tag} repeat {r + 1}/{spec['repeats']}: {rates[-1]:,.0f} env steps/s ({dt:.2f} s)")

    finite = all(np.isfinite(np.asarray(leaf)).all() for leaf in state
                 if np.issubdtype(leaf.dtype, np.floating))
    out.update(status="ok", dispatches_per_repeat=n_dispatch,
               env_steps_per_repeat=batch * k * n_dispatch, repeat_s=times,
               steps_per_s_repeats=rates, steps_per_s=statistics.median(rates),
               steady_dispatch_s=statistics.median(times) / n_dispatch,
               final_state_finite=bool(finite))
    _log(f"{tag} median {out['steps_per_s']:,.0f} env steps/s"
         + ("" if out["final_state_finite"] else "  (WARNING: non-finite state)"))
    return out


def _mujoco_initial_states(mj, model, n_cubes: int, n: int, rng):
    """Full-physics initial states placed like ModularFetchArm.reset (fingers half open, cubes
    sampled in the start square >= 10 cm from the gripper and from each other)."""
    import numpy as np

    from curious_bench.tasks import fetch_arm, scene

    data = mj.MjData(model)
    spec = mj.mjtState.mjSTATE_FULLPHYSICS
    states = np.empty((n, mj.mj_stateSize(model, spec)))
    cubes = [int(model.jnt_qposadr[model.joint(f"cube{i}").id]) for i in range(n_cubes)]
    centre = np.asarray(scene.GRIPPER_START[:2])
    for b in range(n):
        mj.mj_resetData(model, data)
        data.qpos[3:5] = scene.FINGER_OPEN / 2
        placed = [centre]
        for a in cubes:
            for _ in range(1000):
                half = fetch_arm.CUBE_START_RANGE
                xy = centre + rng.uniform(-half, half, 2)
                if all(np.linalg.norm(xy - p) >= fetch_arm.CUBE_MIN_SEPARATION for p in placed):
                    break
            placed.append(xy)
            data.qpos[a:a + 7] = [*xy, scene.CUBE_REST_Z, 1.0, 0.0, 0.0, 0.0]
        mj.mj_forward(model, data)
        mj.mj_getState(model, data, states[b], spec)
    return states


def _mujoco_controls(model, n: int, env_steps: int, n_substeps: int, rng):
    """Open-loop random controls with the env's action semantics: the gripper target walks by
    MAX_DISPLACEMENT * U(-1, 1) per control step (clipped to the ctrl range), the fingers get
    0.5 * FINGER_OPEN * (1 + U(-1, 1)); each held for n_substeps physics steps."""
    import numpy as np

    from curious_bench.tasks import fetch_arm, scene

    lo, hi = model.actuator_ctrlrange[:3, 0], model.actuator_ctrlrange[:3, 1]
    a = rng.uniform(-1.0, 1.0, (n, env_steps, 4))
    target = np.zeros((n, 3))
    ctrl = np.empty((n, env_steps, model.nu))
    for t in range(env_steps):
        target = np.clip(target + fetch_arm.MAX_DISPLACEMENT * a[:, t, :3], lo, hi)
        finger = 0.5 * scene.FINGER_OPEN * (1.0 + a[:, t, 3:4])
        ctrl[:, t] = np.concatenate([target, finger, finger], axis=1)
    return np.repeat(ctrl, n_substeps, axis=1)


def measure_mujoco(spec: dict) -> dict:
    import mujoco as mj
    import numpy as np
    from mujoco import rollout

    from curious_bench import tasks
    from curious_bench.tasks import scene

    cfg = tasks.task_config(spec["task"])
    # Exactly the model ModularFetchArm.__init__ builds (env.mj_model), without building the MJX
    # system (which would start a JAX runtime in this process).
    model = mj.MjModel.from_xml_string(scene.build_mjcf(cfg.n_cubes, cfg.physics))
    n_sub = cfg.physics.n_substeps
    nbatch, env_steps, threads = spec["rollouts"], spec["env_steps"], spec["threads"]
    tag = f"[mujoco-c {spec['task']} threads={threads}]"
    rng = np.random.default_rng(spec["seed"])
    init = _mujoco_initial_states(mj, model, cfg.n_cubes, nbatch, rng)
    ctrl = _mujoco_controls(model, nbatch, env_steps, n_sub, rng)
    nstep = env_steps * n_sub
    state_out = np.empty((nbatch, nstep, init.shape[1]))
    datas = [mj.MjData(model) for _ in range(max(1, threads))]
    out = {"kind": "mujoco", "task": spec["task"], "threads": threads, "rollouts": nbatch,
           "env_steps_per_rollout": env_steps, "n_substeps": n_sub,
           "physics_timestep_s": cfg.physics.timestep, "control_dt_s": cfg.physics.control_dt,
           "mujoco_version": mj.__version__}
    # nthread=0: rollouts run on the calling thread (the one-thread reference).
    with rollout.Rollout(nthread=0 if threads <= 1 else threads) as ro:
        def run() -> float:
            t = time.perf_counter()
            ro.rollout(model, datas, init, ctrl, state=state_out)
            return time.perf_counter() - t

        _log(f"{tag} warm-up ({nbatch} rollouts x {env_steps} env steps x {n_sub} substeps)")
        t_one = run()
        reps = max(1, math.ceil(spec["min_time"] / max(t_one, 1e-9)))
        rates = []
        for r in range(spec["repeats"]):
            dt = sum(run() for _ in range(reps))
            rates.append(reps * nbatch * env_steps / dt)
            _log(f"{tag} repeat {r + 1}/{spec['repeats']}: {rates[-1]:,.0f} env steps/s "
                 f"({rates[-1] * n_sub:,.0f} physics steps/s, {dt:.2f} s)")
    out.update(status="ok", calls_per_repeat=reps, steps_per_s_repeats=rates,
               steps_per_s=statistics.median(rates),
               physics_steps_per_s=statistics.median(rates) * n_sub,
               final_state_finite=bool(np.isfinite(state_out[:, -1]).all()))
    _log(f"{tag} median {out['steps_per_s']:,.0f} env steps/s")
    return out


def worker_main(spec: dict, result_path: str) -> None:
    if spec["kind"] == "jax":
        _set_device_count(spec["devices"])
        result = measure_jax(spec)
    elif spec["kind"] == "mujoco":
        result = measure_mujoco(spec)
    else:
        raise ValueError(f"unknown worker kind {spec['kind']!r}")
    pathlib.Path(result_path).write_text(json.dumps(result))


# ================================================================================================
# Orchestrator side.
# ================================================================================================

def _stream(proc: subprocess.Popen, prefix: str, sink: list) -> None:
    for line in proc.stdout:
        sink.append(line)
        print(prefix + line, end="", flush=True)


def run_child(cmd: list[str], timeout: float, prefix: str = "  ",
              env: dict | None = None) -> tuple[int | None, list[str], float]:
    """Run `cmd`, forwarding its output; kill it after `timeout` s. Returns (rc or None on
    timeout, output lines, wall seconds)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, cwd=REPO)
    lines: list[str] = []
    reader = threading.Thread(target=_stream, args=(proc, prefix, lines), daemon=True)
    reader.start()
    try:
        rc = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        rc = None
    reader.join(timeout=5)
    return rc, lines, time.perf_counter() - t0


def run_measurement(spec: dict, timeout: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        result = pathlib.Path(tmp) / "result.json"
        env = dict(os.environ)
        if spec["kind"] == "jax":  # also set here: the child imports jax early via the package
            flags = [f for f in env.get("XLA_FLAGS", "").split() if not f.startswith(DEVICE_FLAG)]
            env["XLA_FLAGS"] = " ".join(flags + [f"{DEVICE_FLAG}={spec['devices']}"])
        cmd = [sys.executable, str(pathlib.Path(__file__).resolve()), WORKER, json.dumps(spec),
               str(result)]
        rc, lines, wall = run_child(cmd, timeout, env=env)
        if rc == 0 and result.exists():
            out = json.loads(result.read_text())
        else:
            out = {k: spec[k] for k in ("kind", "task", "batch", "devices", "threads")
                   if k in spec}
            out["status"] = "timeout" if rc is None else "error"
            out["reason"] = (f"no result after {timeout:.0f} s (killed; a hang in batched "
                             f"LAPACK or a too-long measurement)" if rc is None
                             else f"exit code {rc}: " + "".join(lines[-15:]).strip())
            _log(f"  -> {out['status']}: {out['reason'][:300]}")
        out["process_wall_s"] = wall
        return out


def measure_fetch(args) -> dict:
    py = pathlib.Path(args.fetch_python)
    out = {"kind": "gymnasium_fetch", "env_id": "FetchPickAndPlace-v4", "python": str(py)}
    if not py.exists():
        out.update(status="not available",
                   reason=f"{py} does not exist; create it with: python3.11 -m venv "
                          f".venv-fetchref && .venv-fetchref/bin/pip install -r "
                          f"benchmarks/requirements-fetch-reference.txt")
        _log(f"[fetch] not available: {out['reason']}")
        return out
    cmd = [str(py), str(REPO / "benchmarks" / "fetch_reference.py"),
           "--steps", str(args.fetch_steps), "--repeats", str(args.repeats)]
    _log(f"[fetch] {shlex.join(cmd)}")
    rc, lines, wall = run_child(cmd, args.timeout)
    json_lines = [ln for ln in lines if ln.lstrip().startswith("{")]
    if rc == 0 and json_lines:
        out.update(json.loads(json_lines[-1]), status="ok")
    else:
        out.update(status="not available",
                   reason=("timeout" if rc is None else f"exit code {rc}: ")
                   + "".join(lines[-10:]).strip())
    out["process_wall_s"] = wall
    return out


def _versions() -> dict:
    v = {}
    for name in VERSION_PACKAGES:
        try:
            v[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            v[name] = None
    v["python"] = platform.python_version()
    return v


def _git_commit() -> str | None:
    try:
        r = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True,
                           timeout=10)
        return r.stdout.strip() if r.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def _ok(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r.get("status") == "ok"]


def summarise(report: dict) -> dict:
    """Best figures and ratios from the measurements present so far."""
    task = report["config"]["task"]
    ours = [r for r in _ok(report["throughput"]) if r["task"] == task]
    s: dict = {}
    if ours:
        best = max(ours, key=lambda r: r["steps_per_s"])
        s["best_mjx"] = {k: best[k] for k in ("steps_per_s", "batch", "devices", "scan_steps")}
        for n in sorted({r["devices"] for r in ours}):
            b = max((r for r in ours if r["devices"] == n), key=lambda r: r["steps_per_s"])
            s[f"best_mjx_{n}_device"] = {k: b[k] for k in ("steps_per_s", "batch")}
    dis = report["distractors"]
    base = next((r for r in _ok(dis) if r["task"] == report["config"]["distractor_tasks"][0]),
                None)
    if base:
        s["distractor_ratios"] = {r["task"]: r["steps_per_s"] / base["steps_per_s"]
                                  for r in _ok(dis)}
    mj = _ok(report["reference_mujoco_c"])
    if mj:
        for r in mj:
            s[f"mujoco_c_{r['threads']}_thread"] = r["steps_per_s"]
        s["mujoco_c_best"] = max(r["steps_per_s"] for r in mj)
    fetch = report["reference_gymnasium_fetch"]
    if fetch.get("status") == "ok":
        s["gymnasium_fetch"] = fetch["steps_per_s"]
    if "best_mjx" in s:
        top = s["best_mjx"]["steps_per_s"]
        for r in mj:
            s[f"ratio_best_mjx_vs_mujoco_c_{r['threads']}_thread"] = top / r["steps_per_s"]
        if "gymnasium_fetch" in s:
            s["ratio_best_mjx_vs_gymnasium_fetch"] = top / s["gymnasium_fetch"]
    return s


def _fmt(x, digits=0) -> str:
    if x is None:
        return "—"
    return f"{x:,.{digits}f}"


def render_markdown(report: dict) -> str:
    c, s, m = report["config"], report["summary"], report["machine"]
    lines = [f"# Env throughput — {c['task']}", "",
             f"{report['date']} · {m['cpu_model']} · {m['cores']} cores · "
             f"{m.get('vector_isa') or 'vector ISA not recorded'} · JAX device kind "
             f"{next(iter(m.get('jax_devices', {}).values()), {}).get('device_kind', '?')} · "
             f"jax {report['versions']['jax']} · mujoco-mjx {report['versions']['mujoco-mjx']} · "
             f"mujoco {report['versions']['mujoco']}", "",
             f"`{report['command']}`", "",
             f"Env steps/s, jit(vmap(env.step)), {c['scan_steps']} steps per dispatch in "
             f"lax.scan, random actions, median of {c['repeats']}. Compile = trace + compile of "
             f"the {c['scan_steps']}-step program.", ""]
    devs = sorted({r["devices"] for r in report["throughput"]})
    head = "| batch | " + " | ".join(f"{n} dev steps/s | {n} dev compile s" for n in devs) + " |"
    lines += [head, "|" + "---|" * (1 + 2 * len(devs))]
    for b in c["batch_sizes"]:
        cells = []
        for n in devs:
            r = next((r for r in report["throughput"] if r["batch"] == b and r["devices"] == n
                      and r["task"] == c["task"]), None)
            if r is None:
                cells += ["—", "—"]
            elif r["status"] != "ok":
                cells += [r["status"], "—"]
            else:
                cells += [_fmt(r["steps_per_s"]), _fmt(r["trace_compile_s"], 1)]
        lines.append(f"| {b} | " + " | ".join(cells) + " |")
    if report["distractors"]:
        lines += ["", f"Distractor cost, batch {c['distractor_batch']}, "
                      f"{c['distractor_devices']} device(s):", "",
                  "| task | steps/s | ratio to the first row |", "|---|---|---|"]
        ratios = s.get("distractor_ratios", {})
        for r in report["distractors"]:
            lines.append(f"| {r['task']} | "
                         + (_fmt(r["steps_per_s"]) if r["status"] == "ok" else r["status"])
                         + f" | {_fmt(ratios.get(r['task']), 2)} |")
    lines += ["", "References:", "", "| engine | env steps/s | best MJX / this |", "|---|---|---|"]
    best = s.get("best_mjx", {})
    if best:
        lines.append(f"| MJX best (batch {best['batch']}, {best['devices']} dev) | "
                     f"{_fmt(best['steps_per_s'])} | 1.00 |")
    for r in report["reference_mujoco_c"]:
        label = f"MuJoCo C, mujoco.rollout, {r.get('threads')} thread(s)"
        ratio = s.get(f"ratio_best_mjx_vs_mujoco_c_{r.get('threads')}_thread")
        if r["status"] == "ok":
            lines.append(f"| {label} | {_fmt(r['steps_per_s'])} | {_fmt(ratio, 2)} |")
        else:
            lines.append(f"| {label} | {r['status']} | — |")
    f = report["reference_gymnasium_fetch"]
    if f:
        label = "Gymnasium-Robotics FetchPickAndPlace-v4 (1 env)"
        if f.get("status") == "ok":
            lines.append(f"| {label} | {_fmt(f['steps_per_s'])} | "
                         f"{_fmt(s.get('ratio_best_mjx_vs_gymnasium_fetch'), 2)} |")
        else:
            lines.append(f"| {label} | {f.get('status')} | — |")
            if f.get("reason"):
                lines += ["", f"Fetch reference: {f['reason'][:300]}"]
    return "\n".join(lines) + "\n"


def write_report(report: dict, out: pathlib.Path) -> None:
    report["summary"] = summarise(report)
    devices = {str(r["devices"]): r["device"] for r in report["throughput"] + report["distractors"]
               if r.get("status") == "ok" and "device" in r}
    report["machine"]["jax_devices"] = devices  # per device count: platform, kind, count
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    out.with_suffix(".md").write_text(render_markdown(report))


WORKER = "--worker"  # `env_throughput.py --worker SPEC RESULT`: one measurement, in a child


@dataclasses.dataclass(frozen=True)
class Args:
    """Env throughput benchmark (MJX vs MuJoCo C vs Gymnasium Fetch)."""

    # Parsed by tyro directly (as the CLI's options are), not through `curious_bench.cli`, so
    # that this parent process imports neither JAX nor the package: each measurement's child
    # sets its own XLA flags first.

    out: pathlib.Path = REPO / "leaderboard" / "benchmarks" / "env_throughput.json"
    """JSON output; the Markdown summary goes next to it (.md)"""
    task: str = "ModularFetch-4M-v2"
    """the task id of the throughput figures"""
    batch_sizes: tuple[int, ...] = (1, 64, 256, 1024)
    """vmapped env batches"""
    devices: int = _cores()
    """host devices for the sharded figures (default: the core count); 1-device figures are
    always measured too"""
    scan_steps: int = 10
    """env steps per dispatch (K)"""
    steps: int | None = None
    """timed env steps per env slot per repeat (rounded up to K); default: as many dispatches
    as fill --min-time"""
    min_time: float = 3.0
    """seconds per timed repeat"""
    repeats: int = 3
    """timed repeats (the best is kept)"""
    warmup: int = 2
    """untimed dispatches after the first"""
    distractor_tasks: tuple[str, ...] = ("ModularFetch-4M-v2", "ModularFetch-4M4D-v2",
                                         "ModularFetch-4M12D-v2", "ModularFetch-4M-v1")
    """the first is the 0-distractor base of the ratios"""
    distractor_batch: int = 256
    """vmapped envs of the distractor figures"""
    distractor_devices: int | None = None
    """device count for the distractor figures (default: --devices)"""
    mujoco_threads: tuple[int, ...] = (1, 2)
    """thread counts of the MuJoCo C reference"""
    mujoco_rollouts: int = 8
    """trajectories per mujoco.rollout call"""
    mujoco_env_steps: int = 500
    """env steps per MuJoCo trajectory"""
    fetch_python: str = str(DEFAULT_FETCH_PYTHON)
    """python of the Gymnasium-Robotics venv"""
    fetch_steps: int = 5000
    """timed Fetch steps per repeat"""
    skip: tuple[Literal["throughput", "distractors", "mujoco", "fetch"], ...] = ()
    """parts not to measure"""
    timeout: float = 900.0
    """seconds before one measurement's process is killed and recorded as 'timeout' (guards
    against the batched-LAPACK hang)"""
    jax_cache_dir: str | None = None
    """enable JAX's persistent compilation cache here (compile times then measure cache
    loads)"""
    seed: int = 0
    """the random actions' seed"""
    quick: bool = False
    """a few-minute run: batches 1 and 64, one short repeat each"""

    def sized(self) -> "Args":
        """The sizes measured: `--quick`'s, or as given."""
        if not self.quick:
            return self
        return dataclasses.replace(self, batch_sizes=(1, 64), min_time=1.0, repeats=1,
                                   distractor_batch=64, mujoco_env_steps=100, fetch_steps=1000)


def parse_args(argv=None) -> Args:
    return tyro.cli(Args, args=argv, prog="benchmarks/env_throughput.py",
                    description=Args.__doc__).sized()


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == [WORKER]:
        worker_main(json.loads(argv[1]), argv[2])
        return
    args = parse_args(argv)
    t_start = time.perf_counter()
    dis_devices = args.distractor_devices or args.devices
    report = {
        "benchmark": "env_throughput",
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "command": shlex.join(["python", *sys.argv]),
        "python_executable": sys.executable,
        "git_commit": _git_commit(),
        "machine": {"cpu_model": provenance.cpu_model(), "cores": _cores(),
                    "vector_isa": provenance.cpu_vector_isa(provenance.cpu_flags(),
                                                            os.environ.get("XLA_FLAGS", "")),
                    "cpu_count": os.cpu_count(), "platform": platform.platform()},
        "versions": _versions(),
        "config": {"task": args.task, "batch_sizes": args.batch_sizes, "devices": args.devices,
                   "scan_steps": args.scan_steps, "steps": args.steps, "min_time": args.min_time,
                   "repeats": args.repeats, "warmup": args.warmup,
                   "distractor_tasks": args.distractor_tasks,
                   "distractor_batch": args.distractor_batch, "distractor_devices": dis_devices,
                   "mujoco_threads": args.mujoco_threads, "mujoco_rollouts": args.mujoco_rollouts,
                   "mujoco_env_steps": args.mujoco_env_steps, "fetch_steps": args.fetch_steps,
                   "timeout_s": args.timeout, "jax_cache_dir": args.jax_cache_dir,
                   "seed": args.seed, "skip": args.skip},
        "notes": [
            "env.step without resets (episodes only truncate; truncation is ignored here)",
            "random actions U(-1,1)^4 drawn inside the lax.scan",
            "N-device figures: XLA_FLAGS=--xla_force_host_platform_device_count=N, batch "
            "sharded with jax.shard_map; each measurement in a fresh process",
            "compile time = trace + XLA compile of the K-step program (lower().compile()); "
            "first_call_minus_steady_s is also recorded",
            "MuJoCo C: same MJCF, same control period (n_substeps physics steps per env step, "
            "ctrl held), open-loop random controls with the env's action semantics; "
            "env steps/s = physics steps/s / n_substeps",
            "Gymnasium Fetch: one env, random actions, resets at truncation included",
        ],
        "throughput": [], "distractors": [], "reference_mujoco_c": [],
        "reference_gymnasium_fetch": {},
    }
    common = {"kind": "jax", "scan_steps": args.scan_steps, "steps": args.steps,
              "min_time": args.min_time, "repeats": args.repeats, "warmup": args.warmup,
              "seed": args.seed, "jax_cache_dir": args.jax_cache_dir}
    _log(f"env_throughput: writing {args.out} (+ .md)")
    _log(f"machine: {report['machine']['cpu_model']}, {report['machine']['cores']} cores; "
         f"versions: {report['versions']}")

    if "throughput" not in args.skip:
        for n in sorted({1, args.devices}):
            for b in args.batch_sizes:
                _log(f"== throughput: {args.task}, batch {b}, {n} device(s)")
                spec = dict(common, task=args.task, batch=b, devices=n)
                report["throughput"].append(run_measurement(spec, args.timeout))
                write_report(report, args.out)

    if "distractors" not in args.skip:
        for task in args.distractor_tasks:
            _log(f"== distractors: {task}, batch {args.distractor_batch}, {dis_devices} device(s)")
            reuse = next((r for r in report["throughput"] if r["task"] == task
                          and r["batch"] == args.distractor_batch
                          and r["devices"] == dis_devices and r["status"] == "ok"), None)
            if reuse:
                _log("  (reusing the throughput measurement)")
                report["distractors"].append(reuse)
            else:
                spec = dict(common, task=task, batch=args.distractor_batch, devices=dis_devices)
                report["distractors"].append(run_measurement(spec, args.timeout))
            write_report(report, args.out)

    if "mujoco" not in args.skip:
        for t in args.mujoco_threads:
            _log(f"== reference: MuJoCo C engine (mujoco.rollout), {t} thread(s)")
            spec = {"kind": "mujoco", "task": args.task, "threads": t,
                    "rollouts": args.mujoco_rollouts, "env_steps": args.mujoco_env_steps,
                    "min_time": args.min_time, "repeats": args.repeats, "seed": args.seed}
            report["reference_mujoco_c"].append(run_measurement(spec, args.timeout))
            write_report(report, args.out)

    if "fetch" not in args.skip:
        _log("== reference: Gymnasium-Robotics FetchPickAndPlace-v4")
        report["reference_gymnasium_fetch"] = measure_fetch(args)
    else:
        report["reference_gymnasium_fetch"] = {"status": "skipped"}
    report["total_wall_s"] = time.perf_counter() - t_start
    write_report(report, args.out)
    _log(f"== summary ({report['total_wall_s']:.0f} s): "
         + json.dumps(report["summary"], indent=None))
    _log(f"wrote {args.out} and {args.out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
