"""Cells share compiled training programs: agents whose selectors differ only in data (curious,
muvfa-random, inverse-competence) run one program per task and budget, and a cell run on a
program another cell compiled trains bitwise as it does on its own."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from curious_bench import protocol as proto
from curious_bench import runner, tasks
from curious_bench.baselines import agents
from curious_bench.baselines import train as tr

SMOKE = proto.get_protocol("smoke")


def _cell(agent: str, **budget) -> proto.CellSpec:
    train = dataclasses.replace(SMOKE.train, **budget) if budget else SMOKE.train
    return proto.CellSpec(proto.STANDIN_TASK, agent, (0, 1), train, SMOKE.name, SMOKE.version)


def _identity(agent: str, train=SMOKE.train) -> tuple:
    return tr.make_train(tasks.make(proto.STANDIN_TASK), train, agents.get(agent)
                         ).program_identity()


def test_selecting_agents_have_one_program_identity_and_the_others_their_own():
    shared = {_identity(a) for a in ("curious", "muvfa-random", "inverse-competence")}
    assert len(shared) == 1
    assert _identity("her-flat") not in shared and _identity("curious-td3") not in shared
    # The epoch count and the stop level are not part of the program (the harness reads them:
    # a run's chunks are, and where it ends); other budget fields are.
    assert _identity("curious", dataclasses.replace(SMOKE.train, n_epochs=7)) in shared
    assert _identity("curious", dataclasses.replace(SMOKE.train, stop_at=0.9)) in shared
    assert _identity("curious", dataclasses.replace(SMOKE.train, n_updates=3)) not in shared


def _primed(trainer: tr.Trainer):
    """A fresh state of 2 seeds whose queues already hold two results per module, module 0's
    a failure then a success (LP 1, competence 0.5): the selectors part from the first cycle."""
    state = jax.jit(jax.vmap(trainer.init))(runner.seed_keys((0, 1)))
    q = state.selector.queues
    q = q.replace(results=q.results.at[:, 0, 1].set(1.0), count=jnp.full_like(q.count, 2))
    return state.replace(selector=state.selector.replace(queues=q))


def test_a_cell_on_a_shared_program_trains_as_on_its_own():
    env = tasks.make(proto.STANDIN_TASK)
    curious, uniform = (tr.make_train(env, SMOKE.train, agents.get(a))
                        for a in ("curious", "muvfa-random"))
    runner._shared.clear()
    _, first = runner._Programs(proto.STANDIN_TASK, curious, 2, None)(_primed(curious), 1)
    programs = runner._Programs(proto.STANDIN_TASK, uniform, 2, None)
    shared = programs(_primed(uniform), 1)
    assert len(runner._shared) == 1 and programs.compile_time == 0.0  # nothing compiled
    runner._shared.clear()  # now muvfa-random compiles a program of its own
    alone = runner._Programs(proto.STANDIN_TASK, uniform, 2, None)(_primed(uniform), 1)
    for got, want in zip(jax.tree.leaves(shared), jax.tree.leaves(alone)):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    # The shared program ran muvfa-random's selector (uniform), not curious's, which differs.
    np.testing.assert_array_equal(alone[1]["selector_probs"], np.float32(1 / 3))
    assert float(first["selector_probs"][0, 0, 0]) > 0.5


def test_runner_cells_of_the_selecting_agents_compile_one_program(tmp_path):
    runner._shared.clear()
    for agent in ("curious", "inverse-competence"):
        runner.run_cell(_cell(agent), str(tmp_path / agent), show_progress=False)
    assert len(runner._shared) == 2  # one init and one training program, for both agents
    assert len({key[0] for key in runner._shared}) == 1
    runner.run_cell(_cell("her-flat"), str(tmp_path / "flat"), show_progress=False)
    assert len({key[0] for key in runner._shared}) == 2
