"""Planner unit tests on small arrays and a toy MuJoCo model of a user's own."""

from __future__ import annotations

import numpy as np
import pytest
from toy_problem import TARGET, ToySystem, make_model, make_problem

from franka_icem.errors import ConfigError, PlanningError
from franka_icem.planners import (
    ICEM,
    ICEMTL,
    PlannerConfig,
    TransferConfig,
    TransferRecorder,
    load_transfer_library,
    make_planner,
    run_mpc,
    save_transfer_library,
)
from franka_icem.planners.base import ORIGIN_REUSED, ORIGIN_SAMPLED, ORIGIN_TRANSFERRED


@pytest.fixture(scope="module")
def model():
    return make_model()


# --- configuration ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"samples": 5, "elites": 10}, "must not exceed samples"),
        ({"horizon": 0}, "horizon"),
        ({"horizon": -3}, "horizon"),
        ({"iterations": 0}, "iterations"),
        ({"momentum": 1.0}, "momentum"),
        ({"population_decay": 0.5}, "population_decay"),
        ({"fraction_elites_reused": 1.5}, "fraction_elites_reused"),
        ({"init_std": 0.0}, "init_std"),
    ],
)
def test_bad_config_is_rejected(changes: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        PlannerConfig(**changes)


def test_bad_transfer_config_is_rejected() -> None:
    with pytest.raises(ConfigError, match="alignment"):
        TransferConfig(alignment="sideways")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="elite_split"):
        TransferConfig(elite_split=(6, -1, 4))


def test_population_decay() -> None:
    cfg = PlannerConfig(samples=100, elites=10, iterations=4, population_decay=2.0)
    assert [cfg.population(i) for i in range(4)] == [100, 50, 25, 20]


def test_unknown_planner_name_lists_choices(model) -> None:
    with pytest.raises(ConfigError, match="rs, cem, icem, icem-tl"):
        make_planner("ppo", make_problem(model))
    with pytest.raises(ConfigError, match="transfer library"):
        make_planner("icem-tl", make_problem(model))


# --- elite shifting and keeping -----------------------------------------------------------------
def test_elites_are_shifted_one_step_with_a_fresh_last_action(model) -> None:
    cfg = PlannerConfig(samples=12, elites=4, iterations=2, horizon=6, fraction_elites_reused=0.5)
    planner = ICEM(make_problem(model), cfg, seed=0)
    state = ToySystem(model).get_state()
    planner.plan(state)
    elites = planner.last.elites
    shifted = planner._elites
    assert shifted.shape == elites.shape
    np.testing.assert_array_equal(shifted[:, :-1], elites[:, 1:])
    assert np.all(shifted[:, -1] >= -1) and np.all(shifted[:, -1] <= 1)
    # iteration 0 of the next step evaluates int(K * fraction) = 2 shifted elites besides samples
    seen: list[np.ndarray] = []
    original = planner.rollout.evaluate

    def spy(state, actions, *robust):
        seen.append(actions.copy())
        return original(state, actions, *robust)

    planner.rollout.evaluate = spy  # type: ignore[method-assign]
    planner.plan(state)
    first = seen[0]
    assert first.shape[0] == cfg.samples + 2
    np.testing.assert_array_equal(first[cfg.samples :], shifted[:2])


def test_kept_elites_are_not_resimulated(model) -> None:
    cfg = PlannerConfig(samples=10, elites=3, iterations=3, horizon=5, shift_elites=False,
                        use_mean_actions=False, population_decay=1.0)
    planner = ICEM(make_problem(model), cfg, seed=1)
    counts: list[int] = []
    original = planner.rollout.evaluate

    def spy(state, actions, *robust):
        counts.append(actions.shape[0])
        return original(state, actions, *robust)

    planner.rollout.evaluate = spy  # type: ignore[method-assign]
    planner.plan(ToySystem(model).get_state())
    assert counts == [10, 10, 10]  # only fresh samples are simulated
    assert planner.last.rollouts == 30
    assert planner.last.physics_steps == 30 * cfg.horizon * 20


def test_best_sequence_is_executed_and_elites_sorted(model) -> None:
    planner = ICEM(make_problem(model), PlannerConfig(samples=16, elites=4, horizon=8), seed=3)
    action = planner.plan(ToySystem(model).get_state())
    info = planner.last
    np.testing.assert_array_equal(action, info.best_actions[0])
    assert np.all(np.diff(info.elite_returns) <= 0)
    assert info.best_return >= info.elite_returns[0] - 1e-12


def test_mean_shift_and_std_reset(model) -> None:
    cfg = PlannerConfig(samples=16, elites=4, horizon=8)
    planner = ICEM(make_problem(model), cfg, seed=3)
    planner.plan(ToySystem(model).get_state())
    mean_after = planner.last.mean
    np.testing.assert_allclose(planner.mean[:-1], mean_after[1:])
    np.testing.assert_allclose(planner.mean[-1], mean_after[-1])
    np.testing.assert_allclose(planner.std, cfg.init_std * np.ones_like(planner.std))


def test_actions_stay_in_the_box(model) -> None:
    planner = ICEM(make_problem(model), PlannerConfig(samples=20, elites=5, init_std=3.0), seed=0)
    for _ in range(3):
        a = planner.plan(ToySystem(model).get_state())
        assert np.all(np.abs(a) <= 1.0)
        assert np.all(np.abs(planner.last.elites) <= 1.0)


def test_wrong_state_size_is_rejected(model) -> None:
    planner = ICEM(make_problem(model), PlannerConfig(samples=8, elites=2, horizon=4))
    with pytest.raises(PlanningError, match="state must have shape"):
        planner.plan(np.zeros(3))


def test_reward_of_wrong_shape_is_rejected(model) -> None:
    problem = make_problem(model)
    bad = type(problem)(model=model, action_to_ctrl=problem.action_to_ctrl,
                        reward=lambda q, v, a: np.zeros(q.shape[0]),
                        action_low=problem.action_low, action_high=problem.action_high)
    planner = ICEM(bad, PlannerConfig(samples=8, elites=2, horizon=4))
    with pytest.raises(PlanningError, match="reward must return shape"):
        planner.plan(ToySystem(model).get_state())


# --- real planning on a user's own model ----------------------------------------------------------
@pytest.mark.parametrize("name", ["cem", "icem"])
def test_planner_reaches_the_target(model, name: str) -> None:
    system = ToySystem(model)
    planner = make_planner(name, make_problem(model), PlannerConfig(horizon=15), seed=0)
    result = run_mpc(system, planner, max_steps=60)
    assert result.success, np.linalg.norm(system.position() - TARGET)
    assert result.steps < 60


def test_settling_keeps_held_action_components_at_their_success_value(model) -> None:
    """After the first success MPC goes on for ``settle_steps``; the held components (the twin's
    gripper command) stay at the value of the step that reached success."""
    system = ToySystem(model)
    planner = make_planner("icem", make_problem(model), PlannerConfig(horizon=15), seed=0)
    result = run_mpc(system, planner, max_steps=80, settle_steps=6, hold_while_settling=(2,))
    assert result.success
    # replay to find the first success step
    replay = ToySystem(model)
    first = None
    for t, a in enumerate(result.actions):
        replay.step(a)
        if first is None and replay.is_success():
            first = t
    assert first is not None and result.steps > first + 1
    settle = result.actions[first + 1:, 2]
    np.testing.assert_array_equal(settle, np.full(settle.shape, result.actions[first, 2]))
    assert not np.all(result.actions[first + 1:, 0] == result.actions[first, 0])  # others move


def test_icem_beats_random_shooting_at_equal_budget(model) -> None:
    errors = {}
    for name in ("rs", "icem"):
        errs = []
        for seed in range(3):
            system = ToySystem(model)
            # equal budget: RS gets all of iCEM's rollouts in its single iteration
            cfg = PlannerConfig(horizon=10, samples=40 if name == "icem" else 120, elites=10)
            planner = make_planner(name, make_problem(model), cfg, seed=seed)
            run_mpc(system, planner, max_steps=25, stop_on_success=False)
            errs.append(np.linalg.norm(system.position() - TARGET))
        errors[name] = float(np.mean(errs))
    assert errors["icem"] < errors["rs"]


def test_a_system_that_does_not_confirm_success_keeps_mpc_planning(model) -> None:
    """``confirm_success`` is asked once success has held for the settle steps; each refusal
    is one more planned step, counted in the result."""

    class Doubting(ToySystem):
        asked = 0

        def confirm_success(self) -> bool:
            self.asked += 1
            return self.asked > 2

    def planner() -> ICEM:
        return make_planner("icem", make_problem(model), PlannerConfig(horizon=15), seed=0)

    plain = run_mpc(ToySystem(model), planner(), max_steps=80, settle_steps=2)
    system = Doubting(model)
    doubted = run_mpc(system, planner(), max_steps=80, settle_steps=2)
    assert plain.success and doubted.success and plain.unconfirmed_stops == 0
    assert system.asked == 3 and doubted.unconfirmed_stops == 2
    assert doubted.steps >= plain.steps + 2  # success may lapse and settle again on the way
    np.testing.assert_array_equal(doubted.actions[:plain.steps], plain.actions)


def test_mpc_stops_when_the_system_can_no_longer_succeed(model) -> None:
    """``failed()`` True after a step ends the run there, unsuccessful, with the step recorded."""

    class Doomed(ToySystem):
        steps = 0

        def step(self, action) -> None:
            super().step(action)
            self.steps += 1

        def failed(self) -> bool:
            return self.steps >= 4

    planner = make_planner("icem", make_problem(model), PlannerConfig(horizon=15), seed=0)
    result = run_mpc(Doomed(model), planner, max_steps=80)
    assert result.steps == 4 and result.failed_at == 4 and not result.success


def test_same_seed_same_plan(model) -> None:
    runs = []
    for _ in range(2):
        planner = make_planner("icem", make_problem(model), PlannerConfig(horizon=10), seed=42)
        runs.append(run_mpc(ToySystem(model), planner, max_steps=8, stop_on_success=False).actions)
    np.testing.assert_array_equal(runs[0], runs[1])


# --- iCEM+TL ------------------------------------------------------------------------------------
def _library(model, tmp_path):
    recorder = TransferRecorder()
    planner = make_planner("icem", make_problem(model), PlannerConfig(horizon=10, elites=10), seed=0)
    result = run_mpc(ToySystem(model), planner, max_steps=12, recorder=recorder)
    lib = recorder.library("toy", {"scale": 0.05}, result.success, {"seed": 0})
    path = save_transfer_library(lib, tmp_path / "toy.npz")
    return load_transfer_library(path)


def test_transfer_library_round_trip(model, tmp_path) -> None:
    lib = _library(model, tmp_path)
    assert lib.elites.shape[1:] == (10, 10, 3)
    assert lib.num_steps == lib.mean.shape[0] == lib.std.shape[0]
    assert np.all(np.diff(lib.elite_returns, axis=1) <= 1e-6)


def test_icem_tl_initialises_from_upstream_and_injects_elites(model, tmp_path) -> None:
    lib = _library(model, tmp_path)
    cfg = PlannerConfig(samples=20, elites=20, horizon=10,
                        transfer=TransferConfig(num_transferred=10, elite_split=(6, 10, 4)))
    planner = ICEMTL(make_problem(model), lib, cfg, seed=0)
    np.testing.assert_allclose(planner.mean, np.clip(lib.mean[0], -1, 1))
    assert np.all(planner.std >= 0.05 - 1e-12)
    injected = planner.injected_sequences()
    np.testing.assert_allclose(injected, lib.elites[0, :10])
    planner.plan(ToySystem(model).get_state())
    # iteration 0: 20 samples + 10 transferred; later iterations max(2K, N / gamma^i) = 40 each
    assert [cfg.population(i) for i in range(3)] == [20, 40, 40]
    assert planner.last.rollouts == 20 + 10 + 40 + 40


def test_quota_selection() -> None:
    returns = np.array([10.0, 9, 8, 7, 6, 5, 4, 3, 2, 1])
    origins = np.array([ORIGIN_SAMPLED] * 5 + [ORIGIN_TRANSFERRED] * 3 + [ORIGIN_REUSED] * 2)
    planner = object.__new__(ICEMTL)
    planner.config = PlannerConfig(samples=10, elites=5, transfer=TransferConfig(elite_split=(1, 2, 2)))
    sel = planner.select_elites(returns, origins)
    # best reused (index 8), best 2 transferred (5, 6), best 2 sampled (0, 1); sorted by return
    assert sel.tolist() == [0, 1, 5, 6, 8]


def test_transfer_alignment(model, tmp_path) -> None:
    lib = _library(model, tmp_path)
    last = lib.num_steps - 1
    assert lib.step_index(last + 5, "clamp") == last
    assert lib.step_index(last + 5, "stop") is None
    assert lib.step_index(0, "phase", downstream_length=100) == 0
    assert lib.step_index(50, "phase", downstream_length=100) == round(50 * lib.num_steps / 100)
    with pytest.raises(ConfigError, match="episode length"):
        lib.step_index(3, "phase")


# --- robust planning ------------------------------------------------------------------------------
def _shift_x(states: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A toy perturbation: the ball starts a little off in x (qpos follows the time in the state)."""
    out = states.copy()
    out[:, 1] += rng.uniform(-0.05, 0.05, size=out.shape[0])
    return out


def test_robust_planning_needs_a_problem_that_can_perturb(model) -> None:
    with pytest.raises(ConfigError, match="perturb"):
        ICEM(make_problem(model), PlannerConfig(robust_trials=3), seed=0)
    with pytest.raises(ConfigError, match="robust_trials"):
        PlannerConfig(robust_trials=0)
    with pytest.raises(ConfigError, match="robust_score"):
        PlannerConfig(robust_score="median")  # type: ignore[arg-type]


def test_robust_returns_are_the_score_over_the_start_states(model) -> None:
    """Every sequence runs from each start; its return is the mean (or quantile) of the runs from
    each start alone, and the recorded states are those of the first start."""
    import dataclasses

    from franka_icem.planners.rollout import BatchRollout

    problem = dataclasses.replace(make_problem(model), perturb=_shift_x)
    state = ToySystem(model).get_state()
    others = _shift_x(np.repeat(state[None], 2, axis=0), np.random.default_rng(1))
    starts = np.concatenate([state[None], others])
    actions = np.random.default_rng(2).uniform(-1, 1, size=(5, 4, 3))
    single = BatchRollout(problem, 5)
    alone = np.stack([single.evaluate(s, actions).returns for s in starts], axis=1)  # (5, 3)
    robust = BatchRollout(problem, 5, trials=3)
    mean = robust.evaluate(state, actions, starts)
    np.testing.assert_allclose(mean.returns, alone.mean(axis=1), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(mean.qpos, single.evaluate(state, actions).qpos, rtol=0, atol=1e-12)
    low = robust.evaluate(state, actions, starts, score="quantile", quantile=0.0)
    np.testing.assert_allclose(low.returns, alone.min(axis=1), rtol=1e-12, atol=1e-12)
    with pytest.raises(PlanningError, match="starts"):
        robust.evaluate(state, actions, np.repeat(state[None], 4, axis=0))


def test_robust_planning_is_reproducible_and_reaches_the_target(model) -> None:
    import dataclasses

    problem = dataclasses.replace(make_problem(model), perturb=_shift_x)
    cfg = PlannerConfig(samples=20, elites=5, iterations=2, horizon=8, robust_trials=3)
    plans = []
    for _ in range(2):
        planner = ICEM(problem, cfg, seed=4)
        system = ToySystem(model)
        result = run_mpc(system, planner, max_steps=60)
        plans.append(result.actions)
        assert result.success
    np.testing.assert_array_equal(plans[0], plans[1])
    assert planner.rollout.trials == 3


def test_robust_worlds_start_perturbed_and_follow_the_executed_actions(model) -> None:
    """The scenario worlds are drawn once, then run the executed actions open loop: on the toy
    model (relative position control, translation invariant in x) each world stays exactly its
    initial shift away from the real system, and is otherwise where the system is."""
    import dataclasses

    problem = dataclasses.replace(make_problem(model), perturb=_shift_x)
    cfg = PlannerConfig(samples=12, elites=4, iterations=2, horizon=6, robust_trials=3)
    planner = ICEM(problem, cfg, seed=1)
    system = ToySystem(model)
    start = system.get_state()
    assert planner.worlds is None
    action = planner.plan(start)
    drawn = planner.worlds
    assert drawn is not None and drawn.shape == (2, start.size)
    shifts = drawn[:, 1] - start[1]
    assert np.all(np.abs(shifts) > 1e-6) and np.all(np.abs(shifts) <= 0.05)
    for _ in range(8):
        system.step(action)
        planner.executed(action)
        action = planner.plan(system.get_state())
    worlds = planner.worlds
    assert worlds is not None
    np.testing.assert_allclose(worlds[:, 1] - system.data.qpos[0], shifts, atol=1e-9)
    np.testing.assert_allclose(worlds[:, 2:4], np.repeat(system.data.qpos[None, 1:3], 2, axis=0), atol=1e-9)
    assert not np.allclose(system.data.qpos[:3], start[1:4])  # the system did move


# --- the reference's choices as options (issue 17) ------------------------------------------------
class _Recording(ICEM):
    """iCEM that records every selection pool (returns, origins) and what it selected."""

    def reset(self, *args, **kwargs) -> None:
        super().reset(*args, **kwargs)
        self.pools: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def select_elites(self, returns, origins):
        idx = super().select_elites(returns, origins)
        self.pools.append((returns.copy(), origins.copy(), idx.copy()))
        return idx


@pytest.mark.parametrize(("elites", "fraction"), [(10, 0.3), (20, 0.3), (7, 0.3), (10, 0.0), (10, 1.0)])
def test_kept_fraction_of_elites_reenters_without_resimulation(model, elites: int, fraction: float) -> None:
    """Iteration i > 0 adds exactly the best int(K * fraction_elites_kept) elites of iteration
    i - 1 to its fresh samples, with their returns, and simulates only the fresh samples."""
    cfg = PlannerConfig(samples=2 * elites, elites=elites, iterations=3, horizon=5, shift_elites=False,
                        use_mean_actions=False, population_decay=1.0, fraction_elites_kept=fraction)
    planner = _Recording(make_problem(model), cfg, seed=1)
    evaluated: list[int] = []
    original = planner.rollout.evaluate

    def spy(state, actions, *robust):
        evaluated.append(actions.shape[0])
        return original(state, actions, *robust)

    planner.rollout.evaluate = spy  # type: ignore[method-assign]
    planner.plan(ToySystem(model).get_state())
    kept = int(elites * fraction)
    assert evaluated == [2 * elites] * 3  # the kept elites are not simulated again
    assert [p[0].size for p in planner.pools] == [2 * elites] + [2 * elites + kept] * 2
    for (prev_returns, _, prev_idx), (returns, _, _) in zip(planner.pools, planner.pools[1:], strict=False):
        best_prev = prev_returns[prev_idx][:kept]  # the previous elites, best first
        np.testing.assert_array_equal(returns[2 * elites:], best_prev)
    assert planner.last.rollouts == 3 * 2 * elites


def test_reference_preset_keeps_thirty_percent_and_default_keeps_all(model) -> None:
    ref = PlannerConfig(elites=10).with_preset("reference")
    assert ICEM(make_problem(model), ref, seed=0).kept_elite_count(10) == 3
    assert ICEM(make_problem(model), PlannerConfig(elites=10), seed=0).kept_elite_count(10) == 10
    with pytest.raises(ConfigError, match="unknown planner preset 'fast'; valid: reference"):
        PlannerConfig().with_preset("fast")


@pytest.mark.parametrize(("changes", "match"), [
    ({"fraction_elites_kept": 1.5}, "fraction_elites_kept must be a number in"),
    ({"fraction_elites_kept": -0.1}, "fraction_elites_kept"),
    ({"noise_normalisation": "pink"}, "noise_normalisation must be one of 'unit', 'colorednoise_v1'"),
])
def test_bad_reference_options_are_rejected(changes: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        PlannerConfig(**changes)


def test_bad_elite_split_mode_is_rejected() -> None:
    with pytest.raises(ConfigError, match="elite_split_mode must be 'counts' or 'scaled'"):
        TransferConfig(elite_split_mode="auto")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="needs an elite_split with a share > 0"):
        TransferConfig(elite_split=(0, 0, 0), elite_split_mode="scaled")


@pytest.mark.parametrize(("normalisation", "variance"), [("unit", 1.0), ("colorednoise_v1", 1.2084),
                                                         ("colorednoise_v2", 1.4168)])
def test_planner_samples_with_the_configured_noise_scale(model, normalisation: str, variance: float) -> None:
    cfg = PlannerConfig(samples=40, elites=10, horizon=30, init_std=0.02, noise_normalisation=normalisation)
    planner = ICEM(make_problem(model), cfg, seed=0)
    noise = (planner.sample(4000) - planner.mean) / planner.std  # no clipping at this std
    assert noise.var() == pytest.approx(variance, rel=0.03)


@pytest.mark.parametrize(("elites", "scaled"), [(10, (3, 5, 2)), (20, (6, 10, 4)), (40, (12, 20, 8))])
def test_scaled_elite_split(elites: int, scaled: tuple[int, int, int]) -> None:
    assert TransferConfig(elite_split_mode="scaled").quotas(elites) == scaled
    assert TransferConfig().quotas(elites) == (6, 10, 4)  # counts: as given, cut at K by the selection


def test_scaled_split_keeps_a_fresh_sample_unless_asked_for_none() -> None:
    split = TransferConfig(elite_split_mode="scaled")
    for k in range(1, 61):
        quotas = split.quotas(k)
        assert quotas is not None and sum(quotas) == k and quotas[2] >= 1
    assert split.quotas(1) == (0, 0, 1) and split.quotas(3) == (1, 1, 1)
    none = TransferConfig(elite_split=(6, 14, 0), elite_split_mode="scaled")  # zero fresh, asked for
    assert none.quotas(10) == (3, 7, 0) and none.quotas(40) == (12, 28, 0)
    assert TransferConfig(elite_split=None, elite_split_mode="scaled").quotas(10) is None


@pytest.mark.parametrize(("mode", "expected"), [("counts", (3, 7, 0)), ("scaled", (3, 5, 2))])
def test_elite_selection_at_k10(mode: str, expected: tuple[int, int, int]) -> None:
    """K = 10, the slide default: 3 shifted elites (int(10 * 0.3)), 10 transferred sequences that
    all beat the 20 fresh samples. Counts cut the paper's (6, 10, 4) to 3 + 7 + 0; scaled quotas
    give 3 + 5 + 2."""
    origins = np.array([ORIGIN_SAMPLED] * 20 + [ORIGIN_REUSED] * 3 + [ORIGIN_TRANSFERRED] * 10)
    returns = np.concatenate([np.linspace(0, 1, 20), [5.0, 4.0, 3.0], np.linspace(10, 20, 10)])
    planner = object.__new__(ICEMTL)
    planner.config = PlannerConfig(samples=20, elites=10, transfer=TransferConfig(elite_split_mode=mode))
    sel = planner.select_elites(returns, origins)
    tags = (ORIGIN_REUSED, ORIGIN_TRANSFERRED, ORIGIN_SAMPLED)
    counts = tuple(int(np.sum(origins[sel] == tag)) for tag in tags)
    assert counts == expected
    assert np.all(np.diff(returns[sel]) <= 0)  # sorted best first


def test_icem_tl_at_k10_keeps_fresh_samples_with_a_scaled_split(model, tmp_path) -> None:
    lib = _library(model, tmp_path)
    picked: dict[str, list[np.ndarray]] = {}
    for mode in ("counts", "scaled"):
        cfg = PlannerConfig(samples=20, elites=10, horizon=10,
                            transfer=TransferConfig(num_transferred=10, elite_split_mode=mode))
        planner = ICEMTL(make_problem(model), lib, cfg, seed=0)
        chosen: list[np.ndarray] = []
        select = planner.select_elites

        def spy(returns, origins, select=select, chosen=chosen):
            idx = select(returns, origins)
            chosen.append(origins[idx])
            return idx

        planner.select_elites = spy  # type: ignore[method-assign]
        system = ToySystem(model)
        for _ in range(3):
            action = planner.plan(system.get_state())
            system.step(action)
        picked[mode] = chosen
    # iteration 0 of the first step has no shifted elites: counts give 10 transferred, 0 fresh
    assert int(np.sum(picked["counts"][0] == ORIGIN_SAMPLED)) == 0
    assert all(int(np.sum(o == ORIGIN_SAMPLED)) >= 2 for o in picked["scaled"])
