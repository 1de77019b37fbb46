"""Seeds spread over devices train bitwise like seeds on one device (`seed_sharding`).

The check runs in a subprocess that asks XLA for 2 CPU devices (the flag must be set before
JAX's backend starts, and this test process has started it already)."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from curious_bench import seed_sharding

SCRIPT = textwrap.dedent("""
    import json, sys
    import jax, numpy as np
    from curious_bench import protocol as proto, runner, runtime

    runtime.enable_compile_cache()
    assert len(jax.devices()) == 2, jax.devices()

    def run(seeds, devices):
        cell = proto.single_cell(proto.STANDIN_TASK, "curious", seeds, n_epochs=3)
        return runner.run_cell(cell, f"{sys.argv[1]}/{devices}-{seeds}", show_progress=False,
                               max_devices=devices).records

    # 3 seeds over 2 devices: padded to [0, 1] and [2, 2]; 3 chunks of 1 epoch, so the state goes
    # through gather and spread between calls. XLA:CPU's floats depend on the vmap width (not on
    # the other seeds' values), so each share is compared with one device at that width.
    spread, first, second = run((0, 1, 2), 2), run((0, 1), 1), run((2, 3), 1)
    same = {k: bool(np.array_equal(spread[k][:2], first[k], equal_nan=True)
                    and np.array_equal(spread[k][2], second[k][0], equal_nan=True))
            for k in spread}
    print(json.dumps({"same": same, "shape": list(spread["epoch"].shape)}))
""")


@pytest.mark.slow
def test_seeds_spread_over_two_devices_train_bitwise_like_one_device(tmp_path):
    env = dict(os.environ, XLA_FLAGS=f"{seed_sharding.DEVICE_FLAG}=2")
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], env=env,
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["shape"] == [3, 3]
    assert result["same"] and all(result["same"].values()), result["same"]


def test_use_host_devices_replaces_an_earlier_count(monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", f"--xla_cpu_foo=1 {seed_sharding.DEVICE_FLAG}=7")
    seed_sharding.use_host_devices(2)
    assert os.environ["XLA_FLAGS"] == f"--xla_cpu_foo=1 {seed_sharding.DEVICE_FLAG}=2"
