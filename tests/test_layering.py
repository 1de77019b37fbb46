"""Layering: the folders are layers that import one way, bottom to top core/ -> tasks/ ->
baselines/ -> curious_bench/ (a module imports only from its own layer or lower ones); no
import cycle among the project's modules, lazy imports included; and the checkers find a
violation when there is one."""

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
# The installed names of the three source folders (pyproject's package-dir).
PACKAGES = {"curious_bench": ROOT / "curious_bench", "curious_bench.core": ROOT / "core",
            "curious_bench.tasks": ROOT / "tasks", "curious_bench.baselines": ROOT / "baselines"}
# Bottom to top: a module may import from its own layer and the ones before it, never after.
LAYERS = ("curious_bench.core", "curious_bench.tasks", "curious_bench.baselines", "curious_bench")


def modules() -> dict[str, pathlib.Path]:
    out = {}
    for package, folder in PACKAGES.items():
        for path in folder.glob("*.py"):
            out[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return out


def _imports(tree: ast.Module):
    """Every import, lazy ones inside functions included: a lazy cycle is still a layering
    cycle (cli -> executors -> ray_executor -> cli was one)."""
    return (n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom)))


def import_graph(mods: dict[str, pathlib.Path]) -> dict[str, set[str]]:
    graph = {}
    for name, path in mods.items():
        package = name if path.stem == "__init__" else name.rsplit(".", 1)[0]
        edges = set()
        for node in _imports(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = node.module or ""
                if node.level:
                    parts = package.split(".")
                    base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
                # `from pkg import mod` imports the module pkg.mod if there is one, else pkg.
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base
                           for a in node.names]
            edges |= {t for t in targets if t in mods and t != name}
        graph[name] = edges
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1: on the DFS path, 2: done

    def visit(node, path):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt, path + [nxt])):
                return cycle
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (cycle := visit(start, [start])):
            return cycle
    return None


def test_the_project_has_no_import_cycle():
    graph = import_graph(modules())
    assert "curious_bench.runner" in graph and graph["curious_bench.runner"]  # it parsed
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


def test_the_checker_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert find_cycle(graph) == ["a", "b", "c", "a"]


def layer_of(module: str) -> int:
    """The index in LAYERS of the package a module belongs to (the longest matching prefix)."""
    matches = [i for i, p in enumerate(LAYERS) if module == p or module.startswith(p + ".")]
    return max(matches, key=lambda i: len(LAYERS[i]))


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Every import from a lower layer into a higher one, as 'importer -> imported'."""
    return sorted(f"{a} -> {b}" for a, targets in graph.items() for b in targets
                  if layer_of(b) > layer_of(a))


def test_layers_import_only_downwards():
    graph = import_graph(modules())
    assert graph["curious_bench.tasks.registry"]  # it parsed: the task registry imports core
    assert upward_imports(graph) == []


def test_the_layer_checker_finds_an_upward_import():
    graph = {"curious_bench.tasks.scene": {"curious_bench.core.errors"},
             "curious_bench.baselines.ddpg": {"curious_bench.tasks.modules"},
             "curious_bench.tasks.modules": {"curious_bench.baselines.replay",
                                             "curious_bench.runner"},
             "curious_bench.core.registry": {"curious_bench.core.errors"}}
    assert upward_imports(graph) == [
        "curious_bench.tasks.modules -> curious_bench.baselines.replay",
        "curious_bench.tasks.modules -> curious_bench.runner"]


FOLDERS = ("core", "tasks", "baselines")  # installed only under curious_bench


def bare_folder_imports(path: pathlib.Path) -> list[str]:
    """Imports of a layer folder by its bare name (`from baselines import train`): it works
    only from the repository root, and loads a second copy of the modules beside the
    installed `curious_bench.baselines`."""
    found = []
    for node in _imports(ast.parse(path.read_text())):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                 else [node.module or ""] if not node.level else [])
        found += [f"{path.relative_to(ROOT)}: {n}" for n in names
                  if n.split(".")[0] in FOLDERS]
    return found


def test_no_file_imports_a_layer_folder_by_its_bare_name():
    files = [p for folder in ("curious_bench", *FOLDERS, "tests", "benchmarks", "examples",
                              "tools", "docs")
             for p in (ROOT / folder).rglob("*.py")]
    assert len(files) > 50
    assert [hit for p in files for hit in bare_folder_imports(p)] == []


def test_the_results_model_and_the_runner_do_not_import_matplotlib():
    """Only the views draw: the run, the model and the scaling and learnability tables import
    without matplotlib (the CLI's `run` included)."""
    import subprocess
    import sys

    code = ("import sys; import curious_bench.runner, curious_bench.results, "
            "curious_bench.scaling, curious_bench.learnability, curious_bench.cli; "
            "print(sorted(m for m in sys.modules if m.startswith('matplotlib')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]"


def test_the_agents_import_without_the_physics():
    """`baselines/` shares only `core/` with the task (the goal size lives there), so importing
    the agents pulls in neither the task family nor MuJoCo."""
    import subprocess
    import sys

    code = ("import sys; import curious_bench.baselines; print(sorted(m for m in sys.modules "
            "if m.startswith(('mujoco', 'curious_bench.tasks'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]"
