"""Protocols as data and the identity of trials."""

import dataclasses
import pathlib

import numpy as np
import pytest

from curious_bench import protocol as proto
from curious_bench.baselines import agents
from curious_bench.core import identity
from curious_bench.core.errors import UserError

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_every_protocol_runs_every_user_agent(monkeypatch):
    # A late registration (an agent of the user's own, imported before the run) joins every
    # protocol; monkeypatch unregisters it afterwards. Quick runs the four reference agents
    # (its measured hour) and the user's, allocation the three that select modules and the
    # user's, develop the paper's three and the user's; the others run every registered agent.
    extra = dataclasses.replace(agents.get("curious"), name="test-late-agent")
    monkeypatch.setattr(agents._AGENTS, "_items", {**agents._AGENTS._items, extra.name: extra})
    assert "curious-td3" in agents.SHIPPED and extra.name not in agents.SHIPPED
    for name in proto.list_protocols():
        p = proto.get_protocol(name)
        if p.points:  # a scaling study compares its two agents
            assert set(p.agents) == set(proto.COMPARED)
            continue
        if name.startswith("learnability"):  # one module alone: the learner, nothing to select
            assert p.agents == ("muvfa-random",)
            continue
        if name == "develop-pilot":  # exploratory, on seeds never confirmatory
            assert p.agents == ("curious", "muvfa-random") and min(p.seeds) >= 100
            continue
        assert "test-late-agent" in p.agents
        users = {a for a in agents.list_agents() if a not in agents.SHIPPED}
        reference = {"quick": proto.QUICK_AGENTS, "allocation": proto.ALLOCATION_AGENTS,
                     "develop": proto.DEVELOP_AGENTS,
                     "perturbation": proto.PERTURBATION_AGENTS}
        expected = ({*reference[name], *users} if name in reference
                    else set(agents.list_agents()))
        assert set(p.agents) == expected
        assert len(p.cells()) == len(p.tasks) * len(p.agents) * max(1, len(p.seed_groups))
        assert {c.agent_name for c in p.cells()} == set(p.agents)


def test_paper_budget_is_spec_section_3():
    p = proto.get_protocol("paper")
    b = p.train
    assert len(p.seeds) == 10
    assert b.n_envs * b.cycles_per_epoch == 950  # 19 workers x 2 rollouts x 25 cycles
    assert b.n_updates * b.cycles_per_epoch == 2500
    # One update saw 19 workers x 256 transitions in the original (averaged MPI gradients).
    assert (b.n_epochs, b.batch_size, b.n_eval) == (316, 19 * 256, 95)
    # The original kept every episode (~300 000); the stated bound keeps half the run...
    run_episodes = b.n_envs * b.cycles_per_epoch * b.n_epochs
    assert b.buffer_episodes >= run_episodes // 2
    # ...so that a cell of 10 vmapped seeds of the largest paper task fits one 80 GB GPU.
    per_seed = proto.replay_bytes(b, "ModularFetch-4M4D-v2")
    assert 3e9 < per_seed < 3.5e9 and len(p.seeds) * per_seed < 40e9


def test_quick_protocol_can_reach_alpha_and_lets_lp_see_the_module_being_learned():
    from curious_bench import tasks

    p = proto.get_protocol("quick")
    assert len(p.seeds) >= 5  # 5 vs 5 can reach alpha = 0.01
    assert set(p.tasks) == {tasks.fetch_id("4M"), tasks.fetch_id("1A15D")}
    for task in p.tasks:
        n = len(tasks.task_config(task).modules)
        tier = proto.tier_summary(p.train, n, agents.get("curious").self_eval_p)
        # Reach gets at least ~10 self-evaluations in the run even among 16 modules.
        assert tier["self_evals_per_module"] >= 10, (task, tier)
    tier = proto.tier_summary(p.train, 16)
    assert tier["env_steps"] == 80_000 and tier["sample_updates"] == 1_536_000
    assert tier["self_evals_per_module_per_epoch"] == pytest.approx(1.0)


def test_develop_protocol_has_cube_modules_distractors_and_a_declared_test():
    from curious_bench import stats, tasks

    p = proto.get_protocol("develop", 1)
    config = tasks.task_config(p.tasks[0])
    kinds = [m.kind for m in config.modules]
    assert kinds.count(tasks.modules.Kind.PUSH) >= 2 and kinds.count(tasks.modules.Kind.REACH) == 1
    assert kinds.count(tasks.modules.Kind.DISTRACT) >= 4
    assert set(proto.DEVELOP_AGENTS) <= set(p.agents) and len(p.seeds) == 10
    assert stats.min_pvalue(len(p.seeds), len(p.seeds)) < p.primary.alpha == 0.01
    assert set(p.primary.modules) == {"push0", "push1"} and p.primary.baseline == "muvfa-random"
    assert p.learner == "small"
    assert all(c.agent.actor_critic.hidden == (128,) * 3 for c in p.cells())
    tier = proto.tier_summary(p.train, len(config.modules), agents.get("curious").self_eval_p)
    # the learner-efficiency winner's ratio, and Push alone's budget to 0.9 (1.33e7) fits
    assert tier["sample_updates_per_env_step"] == pytest.approx(12.8)
    assert tier["sample_updates"] >= 1.33e7 and tier["env_steps"] == 1_600_000
    assert tier["self_evals_per_module_per_epoch"] >= 10


def test_develop_v2_runs_the_papers_task_on_c_with_the_window_scaled_and_a_declared_test():
    from curious_bench import stats, tasks

    p = proto.get_protocol("develop")
    assert p.version == 2 and p.tasks == (tasks.fetch_id("4M"),) and p.backends == ("c",)
    config = tasks.task_config(p.tasks[0])
    assert config.module_names == ("reach", "push0", "pickplace0", "stack0on1")
    assert config.n_distractors == 0  # the pilot's configuration 5: they stop Push
    assert set(proto.DEVELOP_AGENTS) <= set(p.agents) and p.seeds == tuple(range(10))
    assert [c.seeds for c in p.cells(agents=("curious",))] == [(s, s + 1) for s in range(0, 10, 2)]
    assert stats.min_pvalue(5, 5) < p.primary.alpha == 0.01
    assert p.primary.modules == ("push0",) and p.primary.threshold == 0.5
    assert (p.primary.agent, p.primary.baseline) == ("curious", "muvfa-random")
    assert p.learner == "small" and all(c.agent.actor_critic.hidden == (128,) * 3
                                        for c in p.cells())
    v1 = proto.get_protocol("develop", 1)
    assert dataclasses.replace(v1.train, n_epochs=p.train.n_epochs) == p.train  # v1's epochs
    tier = proto.tier_summary(p.train, 4, agents.get("curious").self_eval_p)
    assert tier["sample_updates_per_env_step"] == pytest.approx(12.8)
    assert tier["env_steps"] == p.train.n_epochs * 40_000
    # the window rule, applied to the agents that self-evaluate
    window = proto.scaled_window(p.train, 4, 0.1)
    assert p.window(p.tasks[0], "curious") == window == p.window(p.tasks[0], "muvfa-random")
    assert p.window(p.tasks[0], "her-flat") is None and v1.window(v1.tasks[0], "curious") is None


def test_allocation_protocol_gives_lp_several_self_evaluations_per_module_and_epoch():
    from curious_bench import tasks

    p = proto.get_protocol("allocation")
    assert len(p.seeds) >= 5 and p.tasks == (tasks.fetch_id("1A15D"),)
    assert "her-flat" not in p.agents  # it selects no module: quick compares it
    n = len(tasks.task_config(p.tasks[0]).modules)
    tier = proto.tier_summary(p.train, n, agents.get("curious").self_eval_p)
    quick = proto.tier_summary(proto.get_protocol("quick").train, n)
    # quick's updates, 8x its rollouts: 8 self-evaluations per module per epoch on 16 modules
    assert tier["sample_updates"] == quick["sample_updates"] == 1_536_000
    assert tier["env_steps"] == 8 * quick["env_steps"] == 640_000
    assert tier["self_evals_per_module_per_epoch"] == pytest.approx(8.0)
    # every episode of the run is kept, as in quick
    assert p.train.buffer_episodes == p.train.n_envs * p.train.cycles_per_epoch * p.train.n_epochs


def test_trial_ids_hash_the_resolved_config():
    cell = proto.get_protocol("smoke").cells()[0]
    ids = {proto.trial_id(cell, s) for s in cell.seeds}
    assert len(ids) == len(cell.seeds)
    assert proto.trial_id(cell, 0) == proto.trial_id(dataclasses.replace(cell), 0)  # stable
    longer = dataclasses.replace(cell, train=dataclasses.replace(cell.train, n_epochs=3))
    assert proto.trial_id(longer, 0) != proto.trial_id(cell, 0)
    bumped = dataclasses.replace(cell, protocol_version=cell.protocol_version + 1)
    assert proto.trial_id(bumped, 0) != proto.trial_id(cell, 0)
    other = dataclasses.replace(cell, agent_name=next(a for a in agents.list_agents()
                                                      if a != cell.agent_name))
    assert proto.trial_id(other, 0) != proto.trial_id(cell, 0)
    # A cell's id covers its seeds; a trial's id does not depend on its siblings.
    fewer = dataclasses.replace(cell, seeds=(0,))
    assert proto.cell_id(fewer) != proto.cell_id(cell)
    assert proto.trial_id(fewer, 0) == proto.trial_id(cell, 0)
    with pytest.raises(ValueError, match="not one of the cell's seeds"):
        proto.trial_id(cell, 99)


@pytest.mark.parametrize("change, message", [
    (dict(task_id="Nope-v1"), "unknown task"),
    (dict(agent_name="nope"), "unknown agent"),
    (dict(seeds=()), "zero seeds"),
    (dict(seeds=(1, 1)), "distinct"),
])
def test_bad_cells_are_refused(change, message):
    cell = proto.get_protocol("smoke").cells()[0]
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(cell, **change)


def test_batch_must_fit_in_the_buffer():
    cell = proto.get_protocol("smoke").cells()[0]
    budget = dataclasses.replace(cell.train, batch_size=401, buffer_episodes=8)  # 8 x 50 = 400
    with pytest.raises(ValueError, match="larger than the replay buffer"):
        dataclasses.replace(cell, train=budget)
    dataclasses.replace(cell, train=dataclasses.replace(budget, batch_size=400))


def test_every_achievable_module_needs_an_evaluation_rollout():
    cell = proto.get_protocol("smoke").cells()[0]  # the stand-in: 2 achievable modules
    with pytest.raises(ValueError, match=r"n_eval \(1\) is smaller than the number of achievable"):
        dataclasses.replace(cell, train=dataclasses.replace(cell.train, n_eval=1))
    dataclasses.replace(cell, train=dataclasses.replace(cell.train, n_eval=2))


def test_paper_protocol_checkpoints_every_10_epochs():
    assert proto.get_protocol("paper").chunk_epochs == 10
    assert proto.get_protocol("smoke").chunk_epochs == 1


def test_unknown_protocol():
    with pytest.raises(ValueError, match="unknown protocol"):
        proto.get_protocol("nope")


def test_fetch_protocols_and_studies_use_the_latest_task_version():
    from curious_bench import scaling, tasks

    suffix = f"-v{tasks.LATEST_VERSION}"
    fetch_tasks = [t for name in proto.list_protocols() for t in proto.get_protocol(name).tasks
                   if t.startswith("ModularFetch")]
    fetch_tasks += [p.task_id for name in ("reduced", "full")
                    for p in scaling.get_study(name).points]
    assert fetch_tasks and all(t.endswith(suffix) for t in fetch_tasks)


def test_perturbation_protocol_validates_and_only_it_carries_a_perturbation_in_its_ids():
    p = proto.get_protocol("paper-perturbation")
    assert p.perturbation.after_epochs == 250 < p.train.n_epochs
    cell = p.cells()[0]
    assert proto.resolved_config(cell)["perturbation"]["module"] == "push0"
    plain = dataclasses.replace(cell, perturbation=None)
    assert "perturbation" not in proto.resolved_config(plain)
    assert proto.trial_id(plain, 0) != proto.trial_id(cell, 0)
    with pytest.raises(ValueError, match="has only 100"):
        dataclasses.replace(cell, train=dataclasses.replace(cell.train, n_epochs=100))
    with pytest.raises(ValueError, match="perturbation names module .push5.; the task.s modules"):
        dataclasses.replace(cell, perturbation=dataclasses.replace(p.perturbation,
                                                                   module="push5"))


def test_perturbation_v1_faults_reach_after_allocation_v2s_slowest_mastery_with_room_after():
    from curious_bench import stats, store, tasks

    p = proto.get_protocol("perturbation")
    allocation = proto.get_protocol("allocation")
    assert p.tasks == allocation.tasks and p.backends == ("c",) and len(p.seeds) == 10
    assert p.primary.since_fault and p.primary.modules == ("reach",)
    assert stats.min_pvalue(10, 10) < p.primary.alpha
    assert p.perturbation.module == "reach"
    assert np.linalg.norm(p.perturbation.offset) > 2 * 0.05  # past Reach's 5 cm tolerance
    # allocation's rates: sample-updates per env step, evaluation episodes, episodes kept
    n = len(tasks.task_config(p.tasks[0]).modules)
    tier, alloc = proto.tier_summary(p.train, n), proto.tier_summary(allocation.train, n)
    assert tier["sample_updates_per_env_step"] == alloc["sample_updates_per_env_step"]
    assert (p.train.n_eval, p.train.buffer_episodes) == (allocation.train.n_eval,
                                                       allocation.train.buffer_episodes)
    # The fault comes after every seed of allocation v2's store reached Reach 0.9.
    with store.Store(ROOT / "leaderboard/allocation-v2/results.sqlite", create=False) as s:
        trials = [t for t in s.trials(protocol="allocation")
                  if t.meta["agent"] in proto.PERTURBATION_AGENTS]
    t90 = stats.seeds_time_to_competence(trials, "reach", 0.9)
    assert len(trials) >= 20 and not t90.censored.any()
    assert p.fault_env_steps >= t90.steps.max() + 256_000
    # after it, at least two buffer turnovers: the clean episodes leave, then room to relearn
    per_epoch = p.train.n_envs * p.train.cycles_per_epoch
    after = p.train.n_epochs - p.perturbation.after_epochs
    assert after * per_epoch >= 2 * p.train.buffer_episodes


def test_a_time_since_the_fault_counts_only_later_evaluations():
    from curious_bench import stats

    class T:
        module_names = ("reach",)
        def __init__(self, curve):
            self.epochs = {"eval_success": np.asarray(curve, float)[:, None],
                           "env_steps": np.arange(1, len(curve) + 1) * 10}

    # faulted after epoch 2 (env step 20): the mastered epochs before it do not count
    c = stats.seeds_time_to_competence([T([1, 1, 0, 0.5, 0.95, 1]), T([1, 1, 0, 0, 0, 0])],
                                       "reach", 0.9, since=20)
    assert c.steps.tolist() == [30, 40] and c.censored.tolist() == [False, True]
    assert np.isnan(stats.seeds_time_to_competence([T([1, 1])], "reach", 0.9, since=20).steps[0])
    with pytest.raises(UserError, match="no perturbation"):
        dataclasses.replace(proto.get_protocol("allocation"),
                            primary=proto.PrimaryMeasure(("reach",), 0.9, "curious",
                                                         "muvfa-random", since_fault=True))


def test_the_window_rule_keeps_the_papers_time_constant_and_only_scaling_protocols_move_ids():
    from curious_bench import tasks

    paper = proto.get_protocol("paper")
    n = len(tasks.task_config(tasks.fetch_id("4M4D")).modules)
    assert proto.scaled_window(paper.train, n, 0.1) == 300  # the rule's reference
    develop = proto.get_protocol("develop", 1)
    # develop v1: 32 000 episodes, 457 self-evaluations per module on 7 modules
    assert proto.scaled_window(develop.train, 7, 0.1) == 37  # 0.16 x 457 / 2
    assert not develop.scale_window and develop.window(develop.tasks[0], "curious") is None
    scaled = dataclasses.replace(develop, scale_window=True)
    assert scaled.window(develop.tasks[0], "her-flat") is None  # it never self-evaluates
    cells = {c.agent_name: c for c in scaled.cells(seeds=(0,))}
    w = proto.scaled_window(develop.train, 7, 0.1)
    assert (cells["curious"].agent.selector.window == w
            == cells["muvfa-random"].agent.selector.window)
    plain = {c.agent_name: c for c in develop.cells(seeds=(0,))}
    assert cells["her-flat"].agent == plain["her-flat"].agent
    assert proto.trial_id(cells["curious"], 0) != proto.trial_id(plain["curious"], 0)
    assert proto.trial_id(cells["her-flat"], 0) == proto.trial_id(plain["her-flat"], 0)
    config = proto.resolved_config(cells["curious"])
    assert proto.window_of(config, "curious") == w
    assert proto.window_of(proto.resolved_config(plain["curious"]), "curious") is None


# Golden ids: these literals must never change without a bump of proto.IDENTITY_VERSION, or
# every results store would stop recognising its finished trials (and rerun them).
GOLDEN_IDS = {("smoke", "PointPush-Standin-v1", "curious", 0): "a4db8e13cdcfd2f6",
              ("quick", "ModularFetch-4M-v2", "curious", 0): "cbeae0d7f2dab53b"}


@pytest.mark.parametrize("key", sorted(GOLDEN_IDS))
def test_trial_ids_are_golden(key):
    protocol, task, agent, seed = key
    assert proto.IDENTITY_VERSION == 1
    cell = next(c for c in proto.get_protocol(protocol).cells()
                if (c.task_id, c.agent_name) == (task, agent))
    assert proto.trial_id(cell, seed) == GOLDEN_IDS[key]


def test_renaming_a_config_class_moves_no_trial_id(monkeypatch):
    """Class names in an identity are data (`identity.named`): rename every config class of a
    trial's resolved config, and the golden ids and the committed stores' ids stay."""
    from curious_bench import tasks
    from curious_bench.baselines import ddpg, example_competence, selectors, td3, train
    from curious_bench.tasks import scene, standin

    classes = (train.TrainConfig, train.SensorPerturbation, tasks.TaskConfig,
               scene.PhysicsSettings, standin.StandinConfig, selectors.Uniform,
               selectors.LearningProgress, example_competence.InverseCompetence, ddpg.DDPG,
               td3.TD3)
    names = {cls: (cls.__name__, cls.__qualname__) for cls in classes}
    for cls in classes:  # set and restored by hand: monkeypatch cannot undo __qualname__
        cls.__name__, cls.__qualname__ = (f"Renamed{n}" for n in names[cls])
    try:
        _ids_stay()
        # without the declarations, a rename would move them: the test can fail
        monkeypatch.delattr(train.TrainConfig, "__identity_name__")
        cell = proto.get_protocol("smoke").cells()[0]
        assert proto.trial_id(cell, 0) != GOLDEN_IDS[("smoke", "PointPush-Standin-v1",
                                                      "curious", 0)]
    finally:
        for cls, (name, qualname) in names.items():
            cls.__name__, cls.__qualname__ = name, qualname


def _ids_stay():
    import sqlite3

    for key in GOLDEN_IDS:
        test_trial_ids_are_golden(key)
    root = ROOT / "leaderboard"
    for name, version, path in (("allocation", 2, "allocation-v2"), ("allocation", 1, "allocation"),
                                ("develop", 1, "develop"), ("develop", 2, "develop-v2"),
                                ("perturbation", 1, "perturbation")):
        store = root / path / "results.sqlite"
        if not store.exists():
            continue
        with sqlite3.connect(f"file:{store}?mode=ro", uri=True) as con:
            stored = {r[0] for r in con.execute("SELECT trial_id FROM trials WHERE protocol = ? "
                                                "AND protocol_version = ?",
                                                (name, version))}
        protocol = proto.get_protocol(name, version)
        mine = {proto.trial_id(c, s) for c in protocol.cells() for s in c.seeds}
        assert stored and stored <= mine, (name, version)


def test_a_field_added_with_its_default_keeps_every_trial_id():
    @dataclasses.dataclass(frozen=True)
    class Old:
        a: int = 1

    @dataclasses.dataclass(frozen=True)
    class Old2:  # the same class, later, with a field added the declared way
        a: int = 1
        b: float = identity.added_field(0.0)

    strip = lambda d: {k: v for k, v in d.items() if k != "_type"}  # noqa: E731
    assert strip(proto.jsonable(Old())) == strip(proto.jsonable(Old2()))
    assert strip(proto.jsonable(Old2(b=0.5))) == {"a": 1, "b": 0.5}


def test_changing_an_added_fields_default_cannot_reuse_old_ids():
    @dataclasses.dataclass(frozen=True)
    class Later:  # the field's default moved from its legacy 0.0 to 0.5
        b: float = identity.added_field(0.5, legacy=0.0)

    assert proto.jsonable(Later()) == {"_type": "Later", "b": 0.5}  # a new trial
    assert proto.jsonable(Later(b=0.0)) == {"_type": "Later"}  # the old trials' id


def test_a_learner_preset_sets_every_agents_networks_and_only_its_protocols_ids():
    develop = proto.get_protocol("develop")
    cell = develop.cells(agents=("curious",))[0]
    assert cell.agent.actor_critic.hidden == (128, 128, 128)
    assert proto.learner_of(proto.resolved_config(cell)) == "small"
    assert proto.resolved_config(cell)["agent"]["ddpg"]["hidden"] == [128, 128, 128]
    # the same cell under the original preset: other networks, another id
    original = dataclasses.replace(cell, learner="original")
    assert original.agent.actor_critic.hidden == (256, 256, 256)
    assert proto.trial_id(original, 0) != proto.trial_id(cell, 0)
    assert proto.LEARNER_KEY not in proto.resolved_config(original)


def test_a_protocol_must_give_its_learner_presets_batch_and_updates_per_episode():
    quick = proto.BUDGETS["quick"]  # batch 256, 120 updates per 32 episodes
    with pytest.raises(UserError, match="needs 2.5 updates per episode"):
        proto.Protocol("p", 1, "", (proto.STANDIN_TASK,), ("curious",), (0,), quick,
                       learner="small")
    with pytest.raises(UserError, match="needs batch_size 256"):
        proto.Protocol("p", 1, "", (proto.STANDIN_TASK,), ("curious",), (0,),
                       dataclasses.replace(proto.BUDGETS["develop"], batch_size=512),
                       learner="small")
    with pytest.raises(UserError, match="learner preset 'tiny'"):
        proto.Protocol("p", 1, "", (proto.STANDIN_TASK,), ("curious",), (0,), quick,
                       learner="tiny")


def test_a_primary_measure_must_name_modules_of_the_protocols_tasks():
    measure = proto.PrimaryMeasure(("reach", "push7"), 0.9, "curious", "muvfa-random")
    with pytest.raises(UserError, match=r"\['push7'\]"):
        proto.Protocol("p", 1, "", (proto.STANDIN_TASK,), ("curious",), (0,),
                       proto.BUDGETS["smoke"], primary=measure)


def test_a_protocols_seed_groups_are_the_cells_its_committed_records_were_made_in():
    """Rerunning develop vmaps the seeds as its store's cells did (so on the same CPU kind the
    floats are the same): the registered cells' ids are the stored ones."""
    import pathlib
    import sqlite3

    root = pathlib.Path(__file__).parents[1] / "leaderboard"
    p = proto.get_protocol("develop", 1)
    with sqlite3.connect(f"file:{root / 'develop' / 'results.sqlite'}?mode=ro", uri=True) as con:
        stored = {row for row in con.execute("SELECT DISTINCT cell_id, agent FROM trials")}
    mine = {(proto.cell_id(c), c.agent_name) for c in p.cells()}
    assert stored and stored <= mine, f"develop: {sorted(stored - mine)} are not its cells"
    allocation = proto.get_protocol("allocation")
    assert [c.seeds for c in allocation.cells(agents=("curious",))] == [(10, 11, 12, 13, 14),
                                                                         (15, 16, 17, 18, 19)]
    # Given seeds are split by the groups, each ascending; ungrouped ones form one cell.
    assert [c.seeds for c in allocation.cells(agents=("curious",), seeds=(17, 1, 12, 0, 11))] \
        == [(11, 12), (17,), (0, 1)]
    assert [proto.cell_id(c) for c in allocation.cells(seeds=(13, 11))] == \
        [proto.cell_id(c) for c in allocation.cells(seeds=(11, 13))]
    with pytest.raises(UserError, match="at least one seed"):
        allocation.cells(seeds=())
    with pytest.raises(UserError, match="span 2 of protocol 'allocation'"):
        proto.single_cell(allocation.tasks[0], "curious", (10, 15), protocol="allocation")


def test_seed_groups_must_split_the_protocols_seeds():
    smoke = proto.BUDGETS["smoke"]
    for groups in (((0,), (1,)), ((0, 1), (1, 2)), ((0, 1),)):
        with pytest.raises(UserError, match="do not split its seeds"):
            proto.Protocol("p", 1, "", (proto.STANDIN_TASK,), ("curious",), (0, 1, 2), smoke,
                           seed_groups=groups)


def test_a_renamed_field_keeps_its_stored_name():
    """Field names in an identity are data (`identity.renamed_field`): the agent's actor-critic
    hyperparameters were the field `ddpg` when trials were first stored, and are stored so still
    (the golden ids above are of such trials); without the declaration the key would move."""
    from curious_bench.baselines import agents
    from curious_bench.core import identity

    agent = agents.get("curious")
    stored = proto.jsonable(agent.to_dict())
    assert "ddpg" in stored and "actor_critic" not in stored
    assert stored["ddpg"] == proto.jsonable(dataclasses.asdict(agent.actor_critic))
    (f,) = [f for f in dataclasses.fields(agent) if f.name == "actor_critic"]
    assert identity.stored_name(f) == "ddpg"
    plain = dataclasses.field(default=None)
    plain.name = "actor_critic"
    assert identity.stored_name(plain) == "actor_critic"


def test_an_earlier_version_is_its_own_definition_and_an_unknown_one_a_clear_error():
    v1, v2 = proto.get_protocol("allocation", 1), proto.get_protocol("allocation")
    assert (v1.version, v2.version) == (1, 2) and proto.get_protocol("allocation", 2) is not None
    assert v1.seeds == tuple(range(10)) and v1.backends == ("mjx",) and v1.primary is None
    assert v2.backends == ("c",) and v2.primary is not None
    with pytest.raises(UserError, match=r"protocol 'allocation' has no version 7; its versions: "
                                        r"v1, v2"):
        proto.get_protocol("allocation", 7)
