"""eirl-rl from Python: A*, value iteration, Q-learning, exact and Monte-Carlo evaluation."""

import eirl
import numpy as np
import pytest

RISK18 = [0, 8, 16, 24, 25, 26, 27, 28, 36, 44, 45, 53, 61, 62, 63]
RISK4 = [0, 1, 2, 3, 4, 5, 6, 7, 15, 23, 31, 39, 47, 55, 63]


def bellman_solve(world: eirl.GridWorld, gamma: float, r: np.ndarray) -> np.ndarray:
    """V* by dense value iteration on transition_matrix() (independent of the Rust sweep)."""
    t = world.transition_matrix()  # (S, A, S)
    terminal = np.array([world.map.tile(s) in "HG" for s in range(world.n_states)])
    rew = np.where(terminal[:, None], 0.0, r[None, :])  # r(s, s')
    v = np.zeros(world.n_states)
    for _ in range(10_000):
        q = np.einsum("sat,st->sa", t, rew[:, None, :].repeat(4, 1)[:, 0, :] + gamma * v[None, :])
        v_new = q.max(axis=1)
        if np.abs(v_new - v).max() < 1e-12:
            return v_new
        v = v_new
    raise AssertionError("dense value iteration did not converge")


@pytest.mark.parametrize("slippery,wind", [(False, 0.0), (True, 0.0), (True, 0.2), (False, 0.3)])
def test_value_iteration_matches_a_numpy_bellman_solve(slippery: bool, wind: float) -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), is_slippery=slippery, wind=wind, reward=(100, -10, -1))
    values, policy = eirl.value_iteration(world, gamma=0.9)
    assert values.dtype == np.float64 and policy.dtype == np.int64
    assert values.shape == policy.shape == (64,)
    expect = bellman_solve(world, 0.9, world.state_rewards())
    np.testing.assert_allclose(values, expect, atol=1e-7)
    r = np.linspace(-1.0, 1.0, 64)
    values, _ = eirl.value_iteration(world, gamma=0.8, state_reward=r)
    np.testing.assert_allclose(values, bellman_solve(world, 0.8, r), atol=1e-7)


def test_astar_paths_and_orders() -> None:
    m = eirl.GridMap.builtin("8x8")
    assert eirl.astar(m) == RISK18
    assert eirl.path_risk(m, eirl.astar(m)) == 18.0
    assert eirl.astar(m, order="RDLU") == RISK4
    assert eirl.path_risk(m, RISK4) == 4.0
    assert eirl.astar(m, start=62) == [62, 63]
    assert eirl.count_shortest_paths(m) == 107
    paths = eirl.enumerate_shortest_paths(m, limit=1000)
    assert len(paths) == 107 and RISK4 in paths and RISK18 in paths
    policy = eirl.astar_policy(m)
    assert policy.dtype == np.int64 and policy.shape == (64,) and policy[0] == 1
    assert eirl.astar_policy(m, order="RDLU")[0] == 2


def test_q_learning_reaches_the_optimum_and_is_seeded() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), reward=(100, -10, -1))
    values, _ = eirl.value_iteration(world)
    result = eirl.q_learning(world, episodes=60_000, epsilon=1.0, epsilon_end=0.01, seed=1)
    assert result.q.shape == (64, 4) and result.q.dtype == np.float64
    assert abs(result.q[0].max() - values[0]) < 1e-6
    assert result.episodes == 60_000 and 0 < result.successes <= result.steps
    ev = eirl.evaluate(world, result.policy())
    assert (ev.success_rate, ev.mean_steps) == (1.0, 14.0)
    a = eirl.q_learning(world, episodes=500, seed=5, epsilon_end=0.0, epsilon_decay="linear")
    b = eirl.q_learning(world, episodes=500, seed=5, epsilon_end=0.0, epsilon_decay="linear")
    np.testing.assert_array_equal(a.q, b.q)
    r = eirl.q_learning(world, episodes=100, state_reward=world.state_rewards(), max_steps=5)
    assert r.steps <= 500
    assert "QLearningResult" in repr(r)


def test_exact_evaluation_agrees_with_monte_carlo() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), is_slippery=True, success_rate=0.8, wind=0.2)
    policy = eirl.astar_policy(world.map)
    exact = eirl.evaluate(world, policy)
    assert exact.rollouts is None and exact.success_se is None
    total = exact.success_rate + exact.hole_rate + exact.truncation_rate
    assert abs(total - 1.0) < 1e-9
    mc = eirl.evaluate(world, policy, rollouts=20_000, seed=3)
    assert mc.rollouts == 20_000
    for field, se in [
        ("success_rate", mc.success_se),
        ("hole_rate", mc.hole_se),
        ("mean_steps", mc.steps_se),
        ("mean_risk", mc.risk_se),
    ]:
        assert se is not None
        assert abs(getattr(exact, field) - getattr(mc, field)) <= 4 * se + 1e-12, field
    again = eirl.evaluate(world, list(policy), rollouts=20_000, seed=3)
    assert (again.success_rate, again.mean_risk) == (mc.success_rate, mc.mean_risk)


def test_rollout_follows_the_policy() -> None:
    m = eirl.GridMap.builtin("8x8")
    world = eirl.GridWorld(m)
    states, actions, outcome = eirl.rollout(world, eirl.astar_policy(m), seed=0)
    assert states == RISK18 and outcome == "goal" and len(actions) == 14


def test_bad_input_raises_typed_errors() -> None:
    m = eirl.GridMap.builtin("4x4")
    world = eirl.GridWorld(m)
    walled = eirl.GridMap.from_rows(["SH", "HG"])
    with pytest.raises(eirl.PlanningError, match="no path"):
        eirl.astar(walled)
    with pytest.raises(eirl.InvalidInputError, match="state 5"):
        eirl.astar(m, start=5)
    with pytest.raises(ValueError, match="move order"):
        eirl.astar(m, order="LDRX")
    with pytest.raises(eirl.InvalidInputError, match="gamma"):
        eirl.value_iteration(world, gamma=1.5)
    with pytest.raises(eirl.PlanningError, match="did not converge"):
        # (the deterministic 4x4 is solved exactly in two value-ordered sweeps: use a windy 8x8)
        eirl.value_iteration(eirl.GridWorld(eirl.GridMap.builtin("8x8"), wind=0.1), gamma=0.999, max_iter=2)
    with pytest.raises(eirl.GridWorldError, match="state_reward"):
        eirl.value_iteration(world, state_reward=np.zeros(3))
    with pytest.raises(ValueError, match="alpha"):
        eirl.q_learning(world, alpha=0.0)
    with pytest.raises(ValueError, match="epsilon"):
        eirl.q_learning(world, epsilon=1.5)
    with pytest.raises(ValueError, match="epsilon_decay"):
        eirl.q_learning(world, epsilon_end=0.1, epsilon_decay="cosine")
    with pytest.raises(ValueError, match="epsilon_end"):
        eirl.q_learning(world, epsilon_decay="linear")
    with pytest.raises(eirl.InvalidInputError, match="16 states"):
        eirl.evaluate(world, [0] * 15)
    with pytest.raises(eirl.InvalidInputError, match="action 7"):
        eirl.evaluate(world, [7] * 16)
    with pytest.raises(eirl.InvalidInputError, match="action -1"):
        eirl.evaluate(world, [-1] * 16)
    with pytest.raises(eirl.InvalidInputError, match="rollouts"):
        eirl.evaluate(world, [0] * 16, rollouts=0)
    for cls in (eirl.PlanningError, eirl.InvalidInputError):
        assert issubclass(cls, eirl.EirlError)


@pytest.mark.parametrize("solver", ["policy_iteration", "sweeps"])
@pytest.mark.parametrize("order", ["auto", "value", "alternating", "goal_distance", "state"])
def test_value_iteration_solvers_reach_the_same_fixed_point(solver: str, order: str) -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), is_slippery=True, success_rate=0.8, wind=0.2)
    res = eirl.value_iteration(world, gamma=0.95, full=True, solver=solver, order=order)
    assert isinstance(res, eirl.ValueIterationResult)
    np.testing.assert_allclose(res.values, bellman_solve(world, 0.95, world.state_rewards()), atol=1e-7)
    assert res.q.shape == (64, 4) and res.policy.shape == (64,) and res.residual < 1e-10
    assert res.iterations >= 1 and (solver == "policy_iteration" or res.policy_solves == 0)
    if order != "value":  # the value order solves a policy only once its sweeps are slow
        assert (res.policy_solves > 0) == (solver == "policy_iteration")
    warm = eirl.value_iteration(world, gamma=0.95, full=True, init=res.values, solver=solver, order=order)
    assert warm.iterations <= 2
    np.testing.assert_allclose(warm.values, res.values, atol=1e-8)
    values, policy = eirl.value_iteration(world, gamma=0.95, solver=solver, order=order)
    np.testing.assert_allclose(values, res.values, atol=1e-8)


def test_infinite_horizon_evaluation() -> None:
    m = eirl.GridMap.builtin("8x8")
    world = eirl.GridWorld(m, is_slippery=True, success_rate=0.8, wind=0.2, max_steps=100_000)
    policy = eirl.astar_policy(m)
    limited = eirl.evaluate(world, policy)
    infinite = eirl.evaluate(world, policy, horizon=None)
    for field in ("success_rate", "hole_rate", "truncation_rate", "mean_steps", "mean_risk"):
        assert abs(getattr(limited, field) - getattr(infinite, field)) < 1e-9, field
    assert infinite.unresolved < 1e-10
    short = eirl.evaluate(world, policy, horizon=5)
    assert short.truncation_rate > 0 and short.mean_steps <= 5
    assert eirl.evaluate(world, policy, horizon="limit").success_rate == limited.success_rate
    trapped = eirl.evaluate(eirl.GridWorld(m), [0] * 64, horizon=None)
    assert trapped.truncation_rate == 1.0 and trapped.mean_steps == float("inf")
    with pytest.raises(eirl.InvalidInputError, match="horizon"):
        eirl.evaluate(world, policy, horizon=0)
    with pytest.raises(eirl.InvalidInputError, match="horizon"):
        eirl.evaluate(world, policy, horizon="forever")
    with pytest.raises(eirl.InvalidInputError, match="Monte-Carlo"):
        eirl.evaluate(world, policy, rollouts=10, horizon=None)


def test_value_iteration_bad_options_are_typed_errors() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("4x4"))
    with pytest.raises(eirl.InvalidInputError, match="solver"):
        eirl.value_iteration(world, solver="newton")
    with pytest.raises(eirl.InvalidInputError, match="order"):
        eirl.value_iteration(world, order="random")
    for tol in (0.0, -1.0, float("nan")):
        with pytest.raises(eirl.InvalidInputError, match="tol"):
            eirl.value_iteration(world, tol=tol)
    with pytest.raises(eirl.InvalidInputError, match="gamma = 1 is only allowed"):
        eirl.value_iteration(world, gamma=1.0, state_reward=np.full(16, 0.1))
    values, _ = eirl.value_iteration(world, gamma=1.0)
    assert abs(values[0] - 1.0) < 1e-9
    with pytest.raises(eirl.GridWorldError, match="init"):
        eirl.value_iteration(world, init=np.zeros(3))


@pytest.mark.parametrize("wind", [1e-12, 1e-17, 1e-300])
def test_tiny_winds_are_solved_exactly(wind: float) -> None:
    """A cycling policy leaves its cycle only through the wind: the exact infinite-horizon
    evaluation still gives a distribution (the elimination keeps exits below float64's resolution),
    and the expected steps grow as 1/wind; the step-limited evaluation agrees that nothing ends."""
    world = eirl.GridWorld(eirl.GridMap.builtin("4x4"), wind=wind)
    cycling = [0] * 16  # LEFT everywhere: the start bumps into the wall until the wind pushes it
    ev = eirl.evaluate(world, cycling, horizon=None)
    assert ev.success_rate + ev.hole_rate + ev.truncation_rate == pytest.approx(1.0, abs=1e-9)
    assert ev.hole_rate > 0.5 and ev.mean_steps > 0.1 / wind
    same = eirl.evaluate(eirl.GridWorld(eirl.GridMap.builtin("4x4"), wind=1e-3), cycling, horizon=None)
    assert ev.success_rate == pytest.approx(same.success_rate, abs=0.01)  # the limit wind → 0⁺
    limited = eirl.evaluate(world, cycling, horizon="limit")
    assert limited.truncation_rate == pytest.approx(1.0, abs=1e-6)
