"""Agents from outside the package are found by name through $CURIOUS_BENCH_AGENT_MODULES (or
the `curious_bench.agents` entry-point group), so the CLI, runner and Ray workers see them."""

import os
import subprocess
import sys
import textwrap

import pytest

PLUGIN = textwrap.dedent('''
    import dataclasses
    from curious_bench.baselines import agents
    agents.register(dataclasses.replace(agents.get("curious"), name="my-plugin-agent",
                                        description="a plugin agent for the test"))
''')


def _list_agents(tmp_path, modules: str):
    (tmp_path / "my_plugin_agents.py").write_text(PLUGIN)
    env = dict(os.environ, PYTHONPATH=str(tmp_path), CURIOUS_BENCH_AGENT_MODULES=modules)
    code = "from curious_bench.baselines import agents; print(agents.list_agents())"
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=120)


def test_plugin_agent_is_registered_by_name(tmp_path):
    out = _list_agents(tmp_path, "my_plugin_agents")
    assert out.returncode == 0, out.stderr
    assert "'my-plugin-agent'" in out.stdout and "'curious'" in out.stdout


def test_missing_plugin_module_is_a_clear_error(tmp_path):
    out = _list_agents(tmp_path, "no_such_agents_module")
    assert out.returncode != 0
    assert "cannot import agent module 'no_such_agents_module'" in out.stderr


def test_plugin_module_in_the_working_directory_is_found(tmp_path):
    # As from the console script, whose sys.path starts at the venv's bin/ (-P: no cwd entry)
    (tmp_path / "my_plugin_agents.py").write_text(PLUGIN)
    path = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p not in ("", ".")]
    env = dict(os.environ, CURIOUS_BENCH_AGENT_MODULES="my_plugin_agents",
               PYTHONPATH=os.pathsep.join(path))  # nothing that names the working directory
    code = "from curious_bench.baselines import agents; print(agents.list_agents())"
    out = subprocess.run([sys.executable, "-P", "-c", code], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "'my-plugin-agent'" in out.stdout


def test_an_entry_point_names_its_module_and_object(tmp_path):
    # An installed package's entry point, "module:object" as packaging tools write them
    (tmp_path / "my_plugin_agents.py").write_text(PLUGIN)
    info = tmp_path / "my_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: my-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[curious_bench.agents]\nmine = my_plugin_agents:x\n")
    path = os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")]))
    env = {k: v for k, v in os.environ.items() if k != "CURIOUS_BENCH_AGENT_MODULES"}
    code = "from curious_bench.baselines import agents; print(agents.list_agents())"
    out = subprocess.run([sys.executable, "-c", code], env=dict(env, PYTHONPATH=path),
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "'my-plugin-agent'" in out.stdout


def test_plugin_agent_under_a_taken_name_is_one_line(tmp_path):
    (tmp_path / "taken_name_agents.py").write_text(textwrap.dedent('''
        import dataclasses
        from curious_bench.baselines import agents
        agents.register(dataclasses.replace(agents.get("curious"), description="forgot name="))
    '''))
    env = dict(os.environ, CURIOUS_BENCH_AGENT_MODULES="taken_name_agents")
    code = "import sys; from curious_bench import cli; sys.exit(cli.main(['list']))"
    out = subprocess.run([sys.executable, "-P", "-c", code], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().splitlines() == [
        "curious-bench: error: agent module 'taken_name_agents': agent 'curious' is already "
        "registered (give yours another name)"]


def test_importing_the_package_loads_no_plugins(tmp_path):
    # A bad module name fails only when an agent is looked up, not during the package import
    env = dict(os.environ, CURIOUS_BENCH_AGENT_MODULES="no_such_agents_module")
    code = ("from curious_bench.baselines import agents, example_competence; "
            "assert not agents._plugins_loaded; print(example_competence.INVERSE_COMPETENCE.name)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "inverse-competence"


@pytest.mark.slow
def test_the_example_plugin_runs_and_joins_the_leaderboard(tmp_path):
    """examples/my_agents.py, as the docs tell a user to run it: listed, trained on the smoke
    protocol, ranked against the baseline."""
    import pathlib

    examples = pathlib.Path(__file__).resolve().parents[1] / "examples"
    env = dict(os.environ, CURIOUS_BENCH_AGENT_MODULES="my_agents",
               PYTHONPATH=os.pathsep.join(filter(None, [str(examples),
                                                        os.environ.get("PYTHONPATH")])))
    store, board = tmp_path / "r.sqlite", tmp_path / "board"
    cli = [sys.executable, "-m", "curious_bench.cli"]
    for args in (["list"],
                 ["run", "--protocol", "smoke", "--agent", "my-agent", "muvfa-random",
                  "--store", str(store), "--work-dir", str(tmp_path / "w")],
                 ["leaderboard", "--store", str(store), "--out-dir", str(board)]):
        out = subprocess.run(cli + args, env=env, capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr[-2000:]
        if args[0] == "list":
            assert "my-agent: CURIOUS with eps 0.2" in out.stdout
    assert "| my-agent |" in (board / "leaderboard.md").read_text()


FIXED_SHARES_CHECK = textwrap.dedent('''
    import jax.numpy as jnp
    import fixed_allocation as fa
    from curious_bench.baselines import agents
    from curious_bench.core.errors import UserError

    agent = agents.get("fixed-push")
    sel = agent.selector.build()
    state = sel.init(4)
    assert jnp.allclose(sel.probs(state), jnp.array([0.1, 0.6, 0.2, 0.1]))
    state = sel.update(state, jnp.array([1, 1]), jnp.array([1.0, 1.0]))
    assert float(sel.diagnostics(state)["competence"][1]) == 1.0  # the records still fill
    assert jnp.allclose(sel.probs(state), jnp.array([0.1, 0.6, 0.2, 0.1]))  # and do not steer
    assert agent.with_window(55).selector.window == 55  # a protocol's window rule reaches it
    for bad in (lambda: sel.init(3), lambda: fa.FixedShares((0.5, 0.6)),
                lambda: fa.FixedShares((1.2, -0.2))):
        try:
            bad()
        except UserError as e:
            print("refused:", e)
        else:
            raise AssertionError("not refused")
''')


def test_the_fixed_shares_example_selects_by_its_shares_and_refuses_bad_ones():
    """examples/fixed_allocation.py, a plug-in selector: probabilities are its shares whatever
    the self-evaluations say; wrong module counts and shares that are no distribution are
    one-line errors. In a child process, so its agent stays out of this process's registry."""
    import pathlib

    examples = pathlib.Path(__file__).resolve().parents[1] / "examples"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [
        str(examples), os.environ.get("PYTHONPATH")])))
    out = subprocess.run([sys.executable, "-c", FIXED_SHARES_CHECK], env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    refused = [line for line in out.stdout.splitlines() if line.startswith("refused:")]
    assert len(refused) == 3
    assert "4 shares for a task of 3 modules" in refused[0]
    assert all("sum to 1" in line for line in refused[1:])
