"""Agents from outside the package are found by name through $CURIOUS_BENCH_AGENT_MODULES (or
the `curious_bench.agents` entry-point group), so the CLI, runner and Ray workers see them."""

import os
import subprocess
import sys
import textwrap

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
    env = dict(os.environ, CURIOUS_BENCH_AGENT_MODULES="my_plugin_agents")
    code = "from curious_bench.baselines import agents; print(agents.list_agents())"
    out = subprocess.run([sys.executable, "-P", "-c", code], env=env, cwd=tmp_path,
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
