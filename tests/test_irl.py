"""eirl-irl from Python: features, feature expectations, apprenticeship, simulated operators."""

import pickle

import eirl
import numpy as np
import pytest

EXPERTS = ["RRRRDRRDRDDDDD", "RRRRDRRRDDDDDD", "RRRRRDRDRDDDDD", "RRRRRDRRDDDDDD", "RRRRRRDDRDDDDD"]


@pytest.fixture
def world() -> eirl.GridWorld:
    return eirl.GridWorld(eirl.GridMap.builtin("8x8"))


def greedy_path(world: eirl.GridWorld, policy: np.ndarray) -> list[int]:
    """Follows a deterministic policy on the deterministic map (independent of Rust)."""
    m = world.map
    cols = 8
    s, path = m.start, [m.start]
    while m.tile(s) not in "HG" and len(path) < 200:
        r, c = divmod(s, cols)
        a = int(policy[s])
        r, c = [(r, max(c - 1, 0)), (min(r + 1, 7), c), (r, min(c + 1, 7)), (max(r - 1, 0), c)][a]
        s = r * cols + c
        path.append(s)
    return path


def test_default_features_match_a_numpy_construction(world: eirl.GridWorld) -> None:
    phi = eirl.default_features(world.map)
    assert phi.dtype == np.float64 and phi.shape == (64, 6)
    rows = ["SFFFFFFF", "FFFFFFFF", "FFFHFFFF", "FFFFFHFF", "FFFHFFFF", "FHHFFFHF", "FHFFHFHF", "FFFHFFFG"]
    grid = np.array([list(r) for r in rows])
    holes = np.pad(grid == "H", 1).astype(np.int64)
    level = (holes[:-2, 1:-1] + holes[2:, 1:-1] + holes[1:-1, :-2] + holes[1:-1, 2:]).ravel()
    rr, cc = np.divmod(np.arange(64), 8)
    expect = np.stack(
        [level == 0, level == 1, level >= 2, (grid == "H").ravel(), (grid == "G").ravel(), (14 - rr - cc) / 14.0],
        axis=1,
    ).astype(np.float64)
    np.testing.assert_array_equal(phi, expect)
    assert eirl.one_hot_features(world.map).shape == (64, 64)


def test_feature_expectations_exact_empirical_and_errors(world: eirl.GridWorld) -> None:
    demos = eirl.Demonstrations.from_actions(world, ["RRRRRRRDDDDDDD"])
    policy = np.zeros(64, dtype=np.int64)
    states, actions = demos.states(0), demos.actions(0)
    policy[states[:-1]] = actions
    mu_pi = eirl.feature_expectations(world, policy, gamma=0.9)
    mu_e = eirl.feature_expectations(world, demos, gamma=0.9)
    np.testing.assert_allclose(mu_pi, mu_e, atol=1e-12)
    # Independent: Σ_t γ^t φ(s_t) along the path.
    phi = eirl.default_features(world.map)
    expect = sum(0.9**t * phi[s] for t, s in enumerate(states))
    np.testing.assert_allclose(mu_e, expect, atol=1e-12)
    uniform = np.full((64, 4), 0.25)
    assert eirl.feature_expectations(world, uniform).shape == (6,)
    with pytest.raises(eirl.InvalidInputError):
        eirl.feature_expectations(world, policy, gamma=1.0)
    with pytest.raises(eirl.InvalidInputError):
        eirl.feature_expectations(world, np.full((64, 4), 0.3))
    with pytest.raises(eirl.InvalidInputError):
        eirl.feature_expectations(world, policy, features=np.ones((63, 2)))
    with pytest.raises(eirl.InvalidInputError):
        eirl.feature_expectations(world, "nonsense")


@pytest.mark.parametrize("method", ["max-margin", "projection"])
def test_apprenticeship_learns_the_experts_risk(world: eirl.GridWorld, method: str) -> None:
    demos = eirl.Demonstrations.from_actions(world, EXPERTS)
    res = eirl.apprenticeship(world, demos, method=method, gamma=0.9, epsilon=1e-3, max_iter=50)
    assert res.status == "converged"
    assert res.margins[-1] <= 1e-3
    assert res.w.shape == (6,) and res.mus.shape[1] == 6
    path = greedy_path(world, res.policy())
    assert path[-1] == 63
    assert eirl.path_risk(world.map, path) == 4.0
    r = res.state_reward()
    np.testing.assert_allclose(r, eirl.default_features(world.map) @ res.w)
    if method == "max-margin":
        assert all(b <= a + 1e-7 for a, b in zip(res.margins, res.margins[1:]))
        assert len(res.solver_times) == res.iterations
        assert abs(sum(res.mixture) - 1.0) < 1e-9


def test_q_learning_on_the_learned_reward(world: eirl.GridWorld) -> None:
    demos = eirl.Demonstrations.from_actions(world, EXPERTS)
    res = eirl.apprenticeship(world, demos)
    ql = eirl.q_learning(world, episodes=60_000, state_reward=res.state_reward(), seed=1)
    path = greedy_path(world, ql.policy())
    assert path[-1] == 63
    assert eirl.path_risk(world.map, path) == 4.0


def test_apprenticeship_errors(world: eirl.GridWorld) -> None:
    demos = eirl.Demonstrations.from_actions(world, EXPERTS)
    with pytest.raises(eirl.InvalidInputError, match="method"):
        eirl.apprenticeship(world, demos, method="gradient")
    with pytest.raises(eirl.InvalidInputError, match="max_iter"):
        eirl.apprenticeship(world, demos, max_iter=0)
    with pytest.raises(eirl.InvalidInputError):
        eirl.apprenticeship(world, demos, inner="sarsa")
    other = eirl.GridWorld(eirl.GridMap.builtin("4x4"))
    with pytest.raises(eirl.DemonstrationError):
        eirl.apprenticeship(other, demos)
    with pytest.raises(eirl.InvalidInputError):
        eirl.apprenticeship(world, demos, features=np.full((64, 3), np.nan))


def test_simulated_operators_and_reward_recovery(world: eirl.GridWorld) -> None:
    demos = eirl.simulate_operators(world, operators=5, trials=10, channel="perfect", seed=0, temperature=0.0)
    assert len(demos) == 50
    meta = [demos.metadata(i) for i in range(len(demos))]
    assert {m["operator"] for m in meta} == {f"sim-{i}" for i in range(5)}
    assert all(m["wind"] == 0.1 for m in meta if m["trial"] < 6)
    q = demos.qualified(world)
    assert 0 < len(q) <= 50
    assert all(len(q.actions(i)) == 14 for i in range(len(q)))
    res = eirl.apprenticeship(world, q)
    assert res.status == "converged"
    assert res.distance <= 1e-3
    again = eirl.simulate_operators(world, seed=0, temperature=0.0)
    assert [again.actions(i) for i in range(50)] == [demos.actions(i) for i in range(50)]


def test_confusion_channel_and_errors(world: eirl.GridWorld) -> None:
    c = np.full((4, 4), 0.05) + np.eye(4) * 0.8
    demos = eirl.simulate_operators(world, operators=2, trials=4, channel=c, seed=3)
    steps = [st for i in range(len(demos)) for st in demos.steps(i)]
    assert all(st["decoded"] is not None for st in steps)
    assert any(st["intended"] != st["a"] for st in steps)
    with pytest.raises(eirl.InvalidInputError, match="unknown channel"):
        eirl.simulate_operators(world, channel="telepathy")
    with pytest.raises(eirl.InvalidInputError):
        eirl.simulate_operators(world, channel=np.full((4, 4), 0.5))
    with pytest.raises(eirl.InvalidInputError):
        eirl.simulate_operators(world, channel=np.eye(5))
    five = eirl.simulate_operators(world, operators=1, trials=2, channel=np.eye(5), class_map=[0, 1, 2, 3, 3])
    assert len(five) == 2


def test_demonstrations_inspection_and_pickle(world: eirl.GridWorld) -> None:
    demos = eirl.Demonstrations.from_actions(world, EXPERTS[:2])
    assert len(demos) == 2
    t = demos[1]
    assert t["states"][0] == 0 and t["states"][-1] == 63 and len(t["actions"]) == 14
    assert demos[-1] == t
    assert demos.action_string(0) == EXPERTS[0]
    with pytest.raises(IndexError):
        demos[2]
    back = pickle.loads(pickle.dumps(demos))
    assert [back.actions(i) for i in range(2)] == [demos.actions(i) for i in range(2)]
    with pytest.raises(eirl.DemonstrationError, match="letter"):
        eirl.Demonstrations.from_actions(world, ["RRX"])
    with pytest.raises(eirl.DemonstrationError, match="step 5"):
        eirl.Demonstrations.from_actions(world, ["RRRDDR"])
    assert "Demonstrations(trajectories=2" in repr(demos)


def test_q_learning_guided_by_the_experts(world: eirl.GridWorld) -> None:
    demos = eirl.Demonstrations.from_actions(world, EXPERTS)
    res = eirl.apprenticeship(world, demos)
    r = res.state_reward()
    full = eirl.q_learning(world, episodes=3_000, state_reward=r, guide=demos, lam=1.0, seed=2)
    plain = eirl.q_learning(world, episodes=3_000, state_reward=r, lam=1.0, seed=2)
    # Full expert reliance walks the experts' paths: more successes than plain ε-greedy.
    assert full.successes > plain.successes
    half = eirl.q_learning(world, episodes=60_000, state_reward=r, guide=demos, lam=0.5, seed=2)
    path = greedy_path(world, half.policy())
    assert path[-1] == 63 and eirl.path_risk(world.map, path) == 4.0
    with pytest.raises(eirl.InvalidInputError, match="λ"):
        eirl.q_learning(world, episodes=10, guide=demos, lam=1.5)


def test_eirl_plan_binds_the_core_planner(world: eirl.GridWorld) -> None:
    """``eirl.eirl_plan`` (eirl_irl::eirl_plan): the reward wᵀφ from ``w`` equals the same reward
    given per state (one-hot features make wᵀφ(s) = w_s exactly), and ``q_learning(guide=...)``
    is the same planner."""
    demos = eirl.Demonstrations.from_actions(world, EXPERTS)
    r = eirl.apprenticeship(world, demos).state_reward()
    onehot = eirl.one_hot_features(world.map)
    by_w = eirl.eirl_plan(world, demos, lam=0.5, w=r, features=onehot, episodes=3_000, seed=4)
    by_r = eirl.eirl_plan(world, demos, lam=0.5, state_reward=r, episodes=3_000, seed=4)
    shim = eirl.q_learning(world, episodes=3_000, state_reward=r, guide=demos, lam=0.5, seed=4)
    assert np.array_equal(by_w.q, by_r.q) and np.array_equal(by_r.q, shim.q)
    assert by_r.successes == shim.successes and by_r.steps == shim.steps
    # The default six features with the apprenticeship's w: its own state reward.
    res = eirl.apprenticeship(world, demos)
    six = eirl.eirl_plan(world, demos, lam=0.5, w=res.w, episodes=3_000, seed=4)
    assert np.array_equal(
        six.q, eirl.eirl_plan(world, demos, lam=0.5, state_reward=res.state_reward(), episodes=3_000, seed=4).q
    )
    with pytest.raises(eirl.InvalidInputError, match="not both"):
        eirl.eirl_plan(world, demos, w=r, state_reward=r)
    with pytest.raises(eirl.InvalidInputError, match="only used with w"):
        eirl.eirl_plan(world, demos, features=onehot)
    with pytest.raises(eirl.InvalidInputError, match="λ"):
        eirl.eirl_plan(world, demos, lam=-0.1, episodes=10)
    with pytest.raises(eirl.InvalidInputError):
        eirl.eirl_plan(world, demos, w=[1.0, 2.0], episodes=10)


def test_expert_policy_is_the_experts_last_action_per_state_and_astar_elsewhere(world: eirl.GridWorld) -> None:
    # independent reference: each trajectory votes once per state it visited, with the action of
    # its last visit there; ties go to the lowest action; unvisited states keep the A* action
    noisy = [[0.7, 0.1, 0.1, 0.1], [0.1, 0.7, 0.1, 0.1], [0.1, 0.1, 0.7, 0.1], [0.1, 0.1, 0.1, 0.7]]
    demos = eirl.simulate_operators(world, operators=3, trials=6, channel=noisy, seed=2, wind=0.3)
    counts = np.zeros((world.n_states, 4), dtype=int)
    for i in range(len(demos)):
        last = {int(s): int(a) for s, a in zip(demos.states(i), demos.actions(i))}
        for s, a in last.items():
            counts[s, a] += 1
    want = np.asarray(eirl.astar_policy(world.map), dtype=np.int64)
    visited = counts.sum(axis=1) > 0
    want[visited] = counts[visited].argmax(axis=1)  # argmax takes the first, the lowest action, on ties
    assert (counts.sum(axis=1) > 0).sum() > 10
    np.testing.assert_array_equal(eirl.expert_policy(world, demos), want)


def test_state_reward_and_occupancy_risk_match_their_definitions(world: eirl.GridWorld) -> None:
    grid = world.map
    w = [0.5, -1.0, -2.0, -3.0, 4.0, -0.25]
    np.testing.assert_allclose(
        eirl.state_reward(grid, w), eirl.default_features(grid) @ np.asarray(w), rtol=0, atol=1e-12
    )
    with pytest.raises(eirl.InvalidInputError):
        eirl.state_reward(grid, w[:2])
    with pytest.raises(eirl.InvalidInputError):
        eirl.state_reward(grid, [float("nan")] * 6)
    levels = grid.risk_levels().ravel()
    states = [0, 1, 9, 18, 19, 19, 27]  # 1 → 9 is diagonal: a push after a move
    assert grid.occupancy_risk(states) == sum(2 * int(levels[s]) for s in states)
    with pytest.raises(eirl.InvalidInputError):
        grid.occupancy_risk([0, 64])
