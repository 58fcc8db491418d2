"""The grid world from Python: parity with Gymnasium's FrozenLake-v1, wind, risk levels, errors,
pickling."""

from __future__ import annotations

import pickle

import eirl
import numpy as np
import pytest

MAP_8X8 = ["SFFFFFFF", "FFFFFFFF", "FFFHFFFF", "FFFFFHFF", "FFFHFFFF", "FHHFFFHF", "FHFFHFHF", "FFFHFFFG"]

# Risk levels of the built-in 8x8 map: the number of hole 4-neighbours of each cell, counted by
# hand from MAP_8X8 (holes at 19, 29, 35, 41, 42, 46, 49, 52, 54, 59).
RISK_8X8 = np.array(
    [
        [0, 0, 0, 0, 0, 0, 0, 0],
        [0, 0, 0, 1, 0, 0, 0, 0],
        [0, 0, 1, 0, 1, 1, 0, 0],
        [0, 0, 0, 2, 1, 0, 1, 0],
        [0, 1, 2, 0, 1, 1, 1, 0],
        [1, 2, 1, 2, 1, 1, 1, 1],
        [1, 1, 2, 2, 0, 2, 1, 1],
        [0, 1, 1, 0, 2, 0, 1, 0],
    ]
)


def gym_tensors(
    map_name: str, is_slippery: bool, success_rate: float, reward_schedule: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense T[s, a, s'] (duplicates summed), rewards R[s, a, s'] and a mask of positive entries,
    built from Gymnasium's ``env.unwrapped.P``."""
    gym = pytest.importorskip("gymnasium")
    env = gym.make(
        "FrozenLake-v1",
        map_name=map_name,
        is_slippery=is_slippery,
        success_rate=success_rate,
        reward_schedule=reward_schedule,
    )
    p = env.unwrapped.P
    n = len(p)
    t = np.zeros((n, 4, n))
    r = np.full((n, 4, n), np.nan)
    for s in range(n):
        for a in range(4):
            for prob, s2, rew, _done in p[s][a]:
                t[s, a, s2] += prob
                if prob > 0:
                    assert np.isnan(r[s, a, s2]) or r[s, a, s2] == rew
                    r[s, a, s2] = rew
    env.close()
    return t, r, t > 0


def our_rewards(world: eirl.GridWorld) -> np.ndarray:
    """R[s, a, s'] of our world: the schedule reward of the tile entered, 0 on terminal loops."""
    n = world.n_states
    entry = world.state_rewards()
    terminal = np.array([world.map.tile(s) in "HG" for s in range(n)])
    r = np.broadcast_to(entry, (n, 4, n)).copy()
    r[terminal] = 0.0
    return r


CASES = [
    (name, slippery, rate)
    for name in ("4x4", "8x8")
    for slippery, rate in ((False, 1.0 / 3.0), (True, 1.0 / 3.0), (True, 0.8))
]


@pytest.mark.parametrize(("name", "slippery", "rate"), CASES)
def test_transition_matrix_equals_gymnasium(name: str, slippery: bool, rate: float) -> None:
    t_gym, _, _ = gym_tensors(name, slippery, rate, (1.0, 0.0, 0.0))
    world = eirl.GridWorld(eirl.GridMap.builtin(name), is_slippery=slippery, success_rate=rate)
    t = world.transition_matrix()
    assert t.dtype == np.float64
    assert t.shape == t_gym.shape
    np.testing.assert_allclose(t, t_gym, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("name", "slippery", "rate"), CASES)
@pytest.mark.parametrize("schedule", [(1.0, 0.0, 0.0), (100.0, -10.0, -1.0)])
def test_rewards_equal_gymnasium(name: str, slippery: bool, rate: float, schedule: tuple[float, float, float]) -> None:
    t_gym, r_gym, mask = gym_tensors(name, slippery, rate, schedule)
    world = eirl.GridWorld(eirl.GridMap.builtin(name), is_slippery=slippery, success_rate=rate, reward=schedule)
    assert world.reward == schedule
    r = our_rewards(world)
    np.testing.assert_array_equal(world.transition_matrix() > 0, mask)
    np.testing.assert_array_equal(r[mask], r_gym[mask])


def test_sparse_model_equals_the_dense_matrix() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), is_slippery=True, wind=0.2)
    indptr, nxt, prob = world.transition_model()
    assert indptr.dtype == np.int64 and nxt.dtype == np.int64 and prob.dtype == np.float64
    n = world.n_states
    dense = np.zeros((n * 4, n))
    for row in range(n * 4):
        lo, hi = indptr[row], indptr[row + 1]
        assert np.all(np.diff(nxt[lo:hi]) > 0)
        dense[row, nxt[lo:hi]] = prob[lo:hi]
    np.testing.assert_array_equal(dense.reshape(n, 4, n), world.transition_matrix())


@pytest.mark.parametrize("name", ["4x4", "8x8"])
def test_deterministic_episodes_match_gymnasium(name: str) -> None:
    gym = pytest.importorskip("gymnasium")
    rng = np.random.default_rng(0)
    world = eirl.GridWorld(eirl.GridMap.builtin(name), reward=(100.0, -10.0, -1.0))
    env = gym.make(
        "FrozenLake-v1",
        map_name=name,
        is_slippery=False,
        reward_schedule=(100, -10, -1),
        max_episode_steps=world.max_steps,
    )
    for episode in range(200):
        obs_g, _ = env.reset(seed=episode)
        obs, info = world.reset(seed=episode)
        assert (obs, info["prob"]) == (obs_g, 1.0)
        for _ in range(world.max_steps + 5):
            a = int(rng.integers(4))
            og, rg, term_g, trunc_g, _ = env.step(a)
            o, r, term, trunc, info = world.step(a)
            assert (o, r, term, trunc) == (og, rg, term_g, trunc_g)
            assert info["prob"] == 1.0 and info["deviated"] is False
            if term or trunc:
                break
    env.close()


def test_risk_levels_of_8x8() -> None:
    m = eirl.GridMap.builtin("8x8")
    assert m.to_rows() == MAP_8X8
    levels = m.risk_levels()
    assert levels.dtype == np.int64 and levels.shape == (8, 8)
    np.testing.assert_array_equal(levels, RISK_8X8)
    # Risk of a path: 2 x level summed over every occupied cell; revisits count again.
    top_then_right = list(range(8)) + [r * 8 + 7 for r in range(1, 8)]
    assert eirl.path_risk(m, top_then_right) == 4.0
    assert eirl.path_risk(m, [11, 11, 11]) == 6.0
    assert eirl.path_risk(m, [0, 8, 16, 24, 32, 40]) == 2.0 * (0 + 0 + 0 + 0 + 0 + 1)


@pytest.mark.parametrize(("slippery", "wind"), [(False, 0.1), (False, 0.3), (True, 0.2), (False, 1.0)])
def test_wind_rows_sum_to_one(slippery: bool, wind: float) -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), is_slippery=slippery, wind=wind)
    t = world.transition_matrix()
    assert np.all(t >= 0)
    np.testing.assert_allclose(t.sum(axis=2), 1.0, rtol=0, atol=1e-12)
    # Wind leaves terminal states absorbing.
    for s in range(64):
        if world.map.tile(s) in "HG":
            np.testing.assert_array_equal(t[s, :, s], 1.0)


def test_wind_pushes_after_the_move() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), wind=0.2)
    t = world.transition_matrix()
    # From 9 RIGHT the move lands on 10; the wind pushes it to 9, 18, 11 or 2 with 0.05 each.
    expected = np.zeros(64)
    expected[10] = 0.8
    for s2 in (9, 18, 11, 2):
        expected[s2] += 0.05
    np.testing.assert_allclose(t[9, 2], expected, atol=1e-15)
    assert world.wind == 0.2 and world.with_wind(0.3).wind == 0.3


@pytest.mark.parametrize(("slippery", "wind"), [(False, 0.3), (True, 0.2)])
def test_monte_carlo_frequencies_match_the_model(slippery: bool, wind: float) -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), is_slippery=slippery, wind=wind)
    t = world.transition_matrix()
    n = world.n_states
    counts = np.zeros((n, 4, n))
    rng = np.random.default_rng(1)
    actions = rng.integers(4, size=200_000)
    s, _ = world.reset(seed=1)
    for a in actions:
        s2, _, term, trunc, info = world.step(int(a))
        assert info["prob"] == t[s, a, s2] > 0
        counts[s, a, s2] += 1
        s = world.reset()[0] if term or trunc else s2
    visits = counts.sum(axis=2, keepdims=True)
    expected = visits * t
    sigma = np.sqrt(visits * t * (1 - t))
    assert np.all(np.abs(counts - expected) <= 5 * sigma + 1)
    # Chi-square over the well-visited rows with several outcomes.
    rows = (visits[..., 0] >= 2000) & ((t > 0).sum(axis=2) > 1)
    assert rows.sum() > 20
    pos = (t > 0) & rows[..., None]
    chi2 = float((((counts - expected) ** 2)[pos] / expected[pos]).sum())
    dof = int(((t > 0).sum(axis=2) - 1)[rows].sum())
    assert chi2 <= dof + 6 * np.sqrt(2 * dof), (chi2, dof)


def test_seeded_episodes_are_reproducible() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), is_slippery=True, wind=0.1)

    def run(seed: int) -> list[int]:
        world.reset(seed=seed)
        return [world.step(i % 4)[0] for i in range(300)]

    assert run(5) == run(5)
    assert run(5) != run(6)


def test_truncation_at_max_steps() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), max_steps=3)
    world.reset(seed=0)
    assert [world.step(0)[3] for _ in range(3)] == [False, False, True]
    assert eirl.GridWorld(eirl.GridMap.builtin("8x8")).max_steps == 200
    assert eirl.GridWorld(eirl.GridMap.builtin("4x4")).max_steps == 100


def test_random_maps_are_seeded_and_solvable() -> None:
    a = eirl.GridMap.random(32, p=0.7, seed=3)
    assert a == eirl.GridMap.random(32, p=0.7, seed=3)
    assert a != eirl.GridMap.random(32, p=0.7, seed=4)
    assert (a.rows, a.cols, a.start, a.goals) == (32, 32, 0, [32 * 32 - 1])
    assert eirl.GridMap.parse("random:32:0.7:3") == a
    assert eirl.GridMap.parse("SF/HG").to_rows() == ["SF", "HG"]


def test_render_marks_the_agent() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("4x4"))
    world.reset(seed=0)
    world.step(2)
    assert world.render().splitlines() == ["SAFF", "FHFH", "FFFH", "HFFG"]
    assert "\x1b[" in world.render(color=True)
    assert eirl.GridMap.builtin("4x4").render(path=[0, 1, 2]).splitlines()[0] == "S**F"


BAD_MAPS = [
    ([], "empty"),
    (["SFF", "FG"], "row 1 has 2 cells"),
    (["SFF", "FXG"], "'X' at row 1, column 1"),
    (["SFS", "FFG"], "2 start cells"),
    (["FFF", "FFG"], "0 start cells"),
    (["SFF", "FFF"], "no goal"),
]


@pytest.mark.parametrize(("rows", "message"), BAD_MAPS)
def test_bad_maps_raise_map_error(rows: list[str], message: str) -> None:
    with pytest.raises(eirl.MapError, match=message) as info:
        eirl.GridMap.from_rows(rows)
    assert isinstance(info.value, ValueError) and isinstance(info.value, eirl.EirlError)
    assert isinstance(info.value, eirl.InvalidInputError)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: eirl.GridMap.builtin("9x9"), '"9x9"'),
        (lambda: eirl.GridMap.parse("random:8:x:0"), "random:8:x:0"),
        (lambda: eirl.GridMap.parse("SFX/FFG"), "'X'"),
        (lambda: eirl.GridMap.random(32, p=0.1, seed=0), "no solvable"),
        # An impossible random-map request is a map error too.
        (lambda: eirl.GridMap.random(1), "`size` = 1"),
        (lambda: eirl.GridMap.random(8, p=0.0), "`p` = 0"),
    ],
)
def test_bad_map_requests_raise_map_error(call, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(eirl.MapError, match=message):
        call()


def m8() -> eirl.GridMap:
    return eirl.GridMap.builtin("8x8")


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: eirl.GridWorld(m8(), wind=1.5), "`wind` = 1.5"),
        (lambda: eirl.GridWorld(m8(), wind=float("nan")), "`wind` = NaN"),
        (lambda: eirl.GridWorld(m8(), is_slippery=True, success_rate=-0.1), "`success_rate` = -0.1"),
        (lambda: eirl.GridWorld(m8(), reward=(float("inf"), 0.0, 0.0)), "`reward.goal` = inf"),
        (lambda: eirl.GridWorld(m8(), max_steps=0), "`max_steps` = 0"),
        (lambda: eirl.GridWorld(m8()).with_wind(-0.5), "`wind` = -0.5"),
        (lambda: eirl.GridWorld(m8()).step(0), "must be reset"),
        (lambda: eirl.path_risk(m8(), [0, 1, 3]), "cell 1 to cell 3"),
        (lambda: eirl.path_risk(m8(), [0, 64]), "invalid state 64"),
        (lambda: m8().coords(64), "invalid state 64"),
        (lambda: m8().tile(100), "invalid state 100"),
        (lambda: eirl.GridWorld(eirl.GridMap.random(65, p=0.9, seed=0)).transition_matrix(), "sparse model"),
    ],
)
def test_bad_world_input_raises_gridworld_error(call, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(eirl.GridWorldError, match=message) as info:
        call()
    assert isinstance(info.value, ValueError) and isinstance(info.value, eirl.EirlError)
    assert not isinstance(info.value, eirl.MapError)


@pytest.mark.parametrize("action", [4, -1, 100])
def test_bad_actions_raise_gridworld_error(action: int) -> None:
    world = eirl.GridWorld(m8())
    world.reset(seed=0)
    with pytest.raises(eirl.GridWorldError, match=f"invalid action {action}"):
        world.step(action)
    assert world.state == 0


def test_pickle_round_trip() -> None:
    m = eirl.GridMap.random(16, p=0.8, seed=2)
    assert pickle.loads(pickle.dumps(m)) == m
    world = eirl.GridWorld(m, is_slippery=True, success_rate=0.8, wind=0.1, reward=(100.0, -10.0, -1.0), max_steps=50)
    back = pickle.loads(pickle.dumps(world))
    assert repr(back) == repr(world)
    assert (back.is_slippery, back.success_rate, back.wind, back.reward, back.max_steps) == (
        True,
        0.8,
        0.1,
        (100.0, -10.0, -1.0),
        50,
    )
    np.testing.assert_array_equal(back.transition_matrix(), world.transition_matrix())
    # The default step limit stays a default (not frozen to its value).
    assert pickle.loads(pickle.dumps(eirl.GridWorld(m8()))).max_steps == 200


def test_sample_step_follows_the_transition_model() -> None:
    # the binding's move-then-push sampler against the exact model: chi-square per (s, a) over
    # seeded draws, generous bound; the push it reports moves the agent from `moved` to `next`
    world = eirl.GridWorld(eirl.GridMap.builtin("4x4"), is_slippery=True, success_rate=0.6, wind=0.3)
    t = world.transition_matrix()
    grid = world.map
    draws = 3000
    for s, a in [(0, 2), (5, 1), (6, 3), (9, 0), (14, 2)]:
        counts = np.zeros(world.n_states)
        for seed in range(draws):
            nxt, moved, pushed = world.sample_step(s, a, seed)
            counts[nxt] += 1
            if pushed is None:
                assert nxt == moved
            else:
                (r0, c0), (r1, c1) = grid.coords(moved), grid.coords(nxt)
                assert (r1 - r0, c1 - c0) == {0: (0, -1), 1: (1, 0), 2: (0, 1), 3: (-1, 0)}[pushed]
        p = t[s, a]
        assert counts[p == 0].sum() == 0, f"({s}, {a}) drew a state the model cannot reach"
        expected = draws * p[p > 0]
        chi2 = float(((counts[p > 0] - expected) ** 2 / expected).sum())
        dof = int((p > 0).sum()) - 1
        assert chi2 <= dof + 8 * np.sqrt(2 * dof) + 4, f"({s}, {a}): chi2 {chi2:.1f} with {dof} dof"
    with pytest.raises(eirl.InvalidInputError):
        world.sample_step(16, 0, 0)
    with pytest.raises(eirl.InvalidInputError):
        world.sample_step(0, 4, 0)


def test_step_reports_the_wind_push() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), wind=1.0)
    world.reset(seed=3)
    seen = set()
    for _ in range(200):
        world.reset()
        obs, _, _, _, info = world.step(2)  # RIGHT to state 1, then always pushed (maybe into the border)
        assert (info["pushed"] is None) == (obs == 1) == (not info["deviated"])
        if info["pushed"] is not None:
            assert obs == {0: 0, 1: 9, 2: 2, 3: 1}[info["pushed"]]
            seen.add(info["pushed"])
    assert seen == {0, 1, 2}  # UP from row 0 stays put, so it is no push
