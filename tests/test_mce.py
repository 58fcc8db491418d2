"""Maximum-causal-entropy IRL from Python: the soft backup and the state occupancy against a dense
numpy implementation written here from the conventions, against ``imitation``'s
``mce_partition_fh`` and ``mce_occupancy_measures`` (reference numbers produced by
``benches/python/imitation_reference.py``), MCE IRL's convergence and recovery, EVD and EPIC
against numpy, ``eirl irl --method mce`` and ``eirl demo --irl mce``, and bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import eirl
import numpy as np
import pytest
from eirl.cli import main

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "tests" / "fixtures" / "mce" / "imitation_reference.json"
SAFE = ["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD", "RRRRRDRRDDDDDD", "RRRRDRRRDDDDDD", "RRRRRRDDRDDDDD"]


def worlds() -> list[eirl.GridWorld]:
    return [
        eirl.GridWorld(eirl.GridMap.builtin("4x4"), is_slippery=True),
        eirl.GridWorld(eirl.GridMap.builtin("8x8"), wind=0.2),
        eirl.GridWorld(eirl.GridMap.builtin("8x8"), is_slippery=True, success_rate=0.8, wind=0.1),
    ]


def terminal(world: eirl.GridWorld) -> np.ndarray:
    grid = world.map
    return np.array([grid.tile(s) in ("H", "G") for s in range(world.n_states)])


def reward(world: eirl.GridWorld) -> np.ndarray:
    return np.asarray(eirl.default_features(world.map) @ np.array([0.2, -0.1, -0.8, -1.5, 2.0, -1.0]))


def dense_backup(world: eirl.GridWorld, r: np.ndarray, gamma: float, v: np.ndarray) -> tuple[np.ndarray, ...]:
    """One soft backup of the conventions: Q = P (r + γ V), V = logsumexp Q, π = exp(Q − V);
    V = 0, Q = 0 and π uniform on terminal states."""
    p = world.transition_matrix()
    live = ~terminal(world)
    q = p @ (r + gamma * v)
    m = q.max(axis=1, keepdims=True)
    nv = (m + np.log(np.exp(q - m).sum(axis=1, keepdims=True)))[:, 0]
    pi = np.exp(q - nv[:, None])
    nv[~live], q[~live], pi[~live] = 0.0, 0.0, 0.25
    return nv, q, pi


def dense_occupancy(world: eirl.GridWorld, pi: np.ndarray, gamma: float, horizon: int | None = None) -> np.ndarray:
    """D = Σ_t γ^t P(s_t = s): a linear solve (discounted) or t = 0 … H forward steps, the rows of
    terminal states zeroed so their mass counts once at entry."""
    p = world.transition_matrix()
    n = world.n_states
    live = (~terminal(world)).astype(float)
    start = np.zeros(n)
    start[world.map.start] = 1.0
    if horizon is None:
        p_pi = np.einsum("sa,sat->st", pi, p) * live[:, None]
        return np.linalg.solve(np.eye(n) - gamma * p_pi.T, start)
    pis = pi if pi.ndim == 3 else np.broadcast_to(pi, (horizon, *pi.shape))
    x, d = start, start.copy()
    for t in range(horizon):
        x = gamma * (np.einsum("sa,sat->st", pis[t], p) * live[:, None]).T @ x
        d += x
    return d


@pytest.mark.parametrize("index", range(3))
def test_discounted_soft_backup_and_occupancy_match_numpy(index: int) -> None:
    world = worlds()[index]
    r = reward(world)
    v_ours, q_ours, pi_ours = eirl.soft_value_iteration(world, r, gamma=0.9, tol=1e-13)
    v = np.zeros(world.n_states)
    for _ in range(1500):
        v = dense_backup(world, r, 0.9, v)[0]
    v_ref, q_ref, pi_ref = dense_backup(world, r, 0.9, v)
    assert v_ours.shape == (world.n_states,) and q_ours.shape == pi_ours.shape == (world.n_states, 4)
    np.testing.assert_allclose(v_ours, v_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(q_ours, q_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(pi_ours, pi_ref, rtol=0, atol=1e-9)
    d = eirl.state_occupancy(world, pi_ours, gamma=0.9)
    np.testing.assert_allclose(d, dense_occupancy(world, pi_ref, 0.9), rtol=0, atol=1e-9)
    # Dᵀφ is μ as feature_expectations computes it for the same policy.
    phi = eirl.default_features(world.map)
    np.testing.assert_allclose(d @ phi, eirl.feature_expectations(world, pi_ours, gamma=0.9), rtol=0, atol=1e-9)


@pytest.mark.parametrize("index", range(3))
@pytest.mark.parametrize(("gamma", "horizon"), [(0.9, 9), (1.0, 15)])
def test_finite_horizon_soft_backup_and_occupancy_match_numpy(index: int, gamma: float, horizon: int) -> None:
    world = worlds()[index]
    r = reward(world)
    v_ours, q_ours, pi_ours = eirl.soft_value_iteration(world, r, gamma=gamma, horizon=horizon)
    n = world.n_states
    assert v_ours.shape == (horizon, n) and q_ours.shape == pi_ours.shape == (horizon, n, 4)
    v = np.zeros(n)
    for t in reversed(range(horizon)):
        v, q, pi = dense_backup(world, r, gamma, v)
        np.testing.assert_allclose(v_ours[t], v, rtol=0, atol=1e-9)
        np.testing.assert_allclose(q_ours[t], q, rtol=0, atol=1e-9)
        np.testing.assert_allclose(pi_ours[t], pi, rtol=0, atol=1e-9)
    d = eirl.state_occupancy(world, pi_ours, gamma=gamma, horizon=horizon)
    np.testing.assert_allclose(d, dense_occupancy(world, pi_ours, gamma, horizon), rtol=0, atol=1e-9)
    # A stationary policy with a horizon.
    d0 = eirl.state_occupancy(world, pi_ours[0], gamma=gamma, horizon=horizon)
    np.testing.assert_allclose(d0, dense_occupancy(world, pi_ours[0], gamma, horizon), rtol=0, atol=1e-9)


def reference() -> dict[str, Any]:
    return json.loads(REFERENCE.read_text())


@pytest.mark.parametrize("case", [c["name"] for c in reference()["cases"]])
def test_matches_imitation_mce_partition_fh_and_occupancy(case: str) -> None:
    """``imitation`` on EIRL's model rewritten in its conventions (one extra absorbing sink; the
    mapping is derived in benches/python/imitation_reference.py), mapped back exactly."""
    c = next(c for c in reference()["cases"] if c["name"] == case)
    world = eirl.GridWorld(
        eirl.GridMap.builtin(c["map"]), is_slippery=c["is_slippery"], success_rate=c["success_rate"], wind=c["wind"]
    )
    r = np.asarray(c["state_reward"])
    np.testing.assert_allclose(r, reward_from_reference(world), rtol=0, atol=1e-15)
    gamma, h = c["gamma"], c["horizon"]
    n = world.n_states
    v_im, pi_im = np.asarray(c["V"]), np.asarray(c["pi"])
    q_im = np.asarray(c["Q"]) if "Q" in c else None
    d_im, dcum_im = np.asarray(c["D"]), np.asarray(c["Dcum"])
    assert v_im.shape == (h + 1, n + 1) and d_im.shape == (h + 2, n + 1)
    v, q, pi = eirl.soft_value_iteration(world, r, gamma=gamma, horizon=h)
    live = ~terminal(world)
    for t in range(h):
        shift = r / gamma + gamma ** (h - t) * math.log(4.0)
        np.testing.assert_allclose(v[t], v_im[t, :n] - shift, rtol=0, atol=1e-9)
        if q_im is not None:
            np.testing.assert_allclose(q[t][live], (q_im[t, :n] - shift[:, None])[live], rtol=0, atol=1e-9)
        np.testing.assert_allclose(pi[t][live], pi_im[t, :n][live], rtol=0, atol=1e-9)
    d = eirl.state_occupancy(world, pi, gamma=gamma, horizon=h)
    discounts = gamma ** np.arange(h + 1)
    np.testing.assert_allclose(d, (discounts[:, None] * d_im[: h + 1, :n]).sum(axis=0), rtol=0, atol=1e-9)
    np.testing.assert_allclose(d, (dcum_im - gamma ** (h + 1) * d_im[h + 1])[:n], rtol=0, atol=1e-9)


def reward_from_reference(world: eirl.GridWorld) -> np.ndarray:
    return np.asarray(eirl.default_features(world.map) @ np.asarray(reference()["weights"]))


def test_reference_records_its_versions() -> None:
    doc = reference()
    assert doc["produced_by"] == "benches/python/imitation_reference.py"
    assert doc["versions"]["imitation"] and doc["versions"]["numpy"]


def sample(world: eirl.GridWorld, pi: np.ndarray, n: int, seed: int) -> list[str]:
    """``n`` action strings of the stochastic ``pi`` on a deterministic world (seeded)."""
    rng = np.random.default_rng(seed)
    cum = np.cumsum(pi, axis=1)
    out = []
    for _ in range(n):
        s, _ = world.reset(seed=0)
        letters = []
        for u in rng.random(world.max_steps):
            a = min(int(np.searchsorted(cum[s], u, side="right")), 3)
            letters.append("LDRU"[a])
            s, _, done, _, _ = world.step(a)
            if done:
                break
        out.append("".join(letters))
    return out


def test_mce_converges_and_matches_occupancy() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    demos = eirl.Demonstrations.from_actions(world, SAFE)
    res = eirl.mce_irl(world, demos, l2=1e-3, grad_tol=1e-8)
    assert res.status == "converged" and res.grad_norm <= 1e-8
    np.testing.assert_allclose(res.mu_expert - res.mu_learner, 1e-3 * res.w, rtol=0, atol=1e-8)
    np.testing.assert_allclose(res.gradient, res.mu_expert - res.mu_learner - 1e-3 * res.w, atol=1e-15)
    np.testing.assert_allclose(res.mu_expert, eirl.feature_expectations(world, demos), atol=1e-12)
    phi = eirl.default_features(world.map)
    np.testing.assert_allclose(res.state_reward(), phi @ res.w, atol=1e-12)
    np.testing.assert_allclose(res.occupancy(), eirl.state_occupancy(world, res.policy()), atol=1e-12)
    h = res.history
    assert set(h) == {"grad_norm", "objective", "log_likelihood"}
    assert len(h["grad_norm"]) == res.iterations + 1 and h["grad_norm"][-1] == pytest.approx(res.grad_norm)
    assert h["log_likelihood"][-1] > h["log_likelihood"][0]
    # The greedy policy of the learned reward walks a safe shortest path.
    path = [0]
    s, _ = world.reset(seed=0)
    g = res.greedy_policy()
    for _ in range(20):
        s, _, done, _, _ = world.step(int(g[s]))
        path.append(s)
        if done:
            break
    assert path[-1] == 63 and len(path) == 15
    # With a horizon: time-indexed policy, H × S × 4.
    fh = eirl.mce_irl(world, demos, horizon=30, l2=1e-3)
    assert fh.status == "converged" and fh.policy().shape == (30, 64, 4)


def test_recovers_a_known_soft_optimal_policys_occupancy() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("4x4"))
    phi = eirl.default_features(world.map)
    w_true = np.array([0.0, -0.5, -1.0, -2.0, 3.0, -2.0])
    _, _, pi = eirl.soft_value_iteration(world, phi @ w_true)
    d_true = eirl.state_occupancy(world, pi)
    demos = eirl.Demonstrations.from_actions(world, sample(world, pi, 10_000, seed=3))
    res = eirl.mce_irl(world, demos)
    assert res.status == "converged"
    assert np.abs(res.occupancy() - d_true).sum() / d_true.sum() < 0.03


def test_evd_matches_numpy() -> None:
    world = worlds()[2]
    r = reward(world)
    p = world.transition_matrix()
    live = (~terminal(world)).astype(float)
    _, _, pi = eirl.soft_value_iteration(world, r)
    # V^π = (I − γ P̃_π)⁻¹ r_π with P̃_π's terminal rows zeroed; V* by value iteration.
    p_pi = np.einsum("sa,sat->st", pi, p) * live[:, None]
    v_pi = np.linalg.solve(np.eye(64) - 0.9 * p_pi, p_pi @ r)
    v_star, greedy = eirl.value_iteration(world, state_reward=r.tolist(), tol=1e-13)
    assert eirl.evd(world, r, pi, 0.9) == pytest.approx(v_star[0] - v_pi[0], abs=1e-9)
    assert eirl.evd(world, r, greedy, 0.9) == pytest.approx(0.0, abs=1e-9)
    assert eirl.evd(world, r, np.full((64, 4), 0.25), 0.9) > 0 and eirl.evd(world, r, pi, 0.9) > 0


def epic_numpy(world: eirl.GridWorld, r1: np.ndarray, r2: np.ndarray, gamma: float) -> float:
    """EPIC from its definition on S × A × S arrays: R(s,a,s') = ℓ(s) r(s'); canonicalised with
    S, S' uniform over states and A uniform; Pearson under s uniform over live states, a uniform,
    s' ~ T."""
    p = world.transition_matrix()
    n = world.n_states
    ell = (~terminal(world)).astype(float)

    def canon(r: np.ndarray) -> np.ndarray:
        big = ell[:, None, None] * np.broadcast_to(r[None, None, :], (n, 4, n))
        mean_from = big.mean(axis=(1, 2))  # E_{A, S'}[R(x, A, S')] for every x
        return big + gamma * mean_from[None, None, :] - mean_from[:, None, None] - gamma * big.mean()

    weight = (ell[:, None, None] / ell.sum() / 4.0) * p
    c1, c2 = canon(r1), canon(r2)
    m1, m2 = (weight * c1).sum(), (weight * c2).sum()
    cov = (weight * (c1 - m1) * (c2 - m2)).sum()
    rho = cov / math.sqrt((weight * (c1 - m1) ** 2).sum() * (weight * (c2 - m2) ** 2).sum())
    return math.sqrt((1 - rho) / 2)


def test_epic_matches_numpy() -> None:
    rng = np.random.default_rng(0)
    for world in worlds():
        n = world.n_states
        for _ in range(3):
            r1, r2 = rng.normal(size=n), rng.normal(size=n)
            assert eirl.epic(world, r1, r2, 0.9) == pytest.approx(epic_numpy(world, r1, r2, 0.9), abs=1e-12)
        assert eirl.epic(world, r1, 2.5 * r1) == pytest.approx(0.0, abs=1e-7)
        assert eirl.epic(world, r1, -r1) == pytest.approx(1.0, abs=1e-12)


def test_bad_input_is_typed() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    demos = eirl.Demonstrations.from_actions(world, SAFE)
    r = np.zeros(64)
    r[5] = np.nan
    with pytest.raises(eirl.InvalidInputError, match="state_reward"):
        eirl.soft_value_iteration(world, r)
    with pytest.raises(eirl.InvalidInputError, match="horizon"):
        eirl.soft_value_iteration(world, np.zeros(64), horizon=0)
    with pytest.raises(eirl.InvalidInputError, match="horizon"):
        eirl.mce_irl(world, demos, horizon=0)
    with pytest.raises(eirl.InvalidInputError, match="gamma"):
        eirl.soft_value_iteration(world, np.zeros(64), gamma=1.0)
    with pytest.raises(eirl.InvalidInputError, match="shape"):
        eirl.state_occupancy(world, np.full((64, 3), 1 / 3))
    with pytest.raises(eirl.InvalidInputError, match="distribution"):
        eirl.state_occupancy(world, np.full((64, 4), 0.3))
    with pytest.raises(eirl.DemonstrationError, match="horizon"):
        eirl.mce_irl(world, demos, horizon=5)
    with pytest.raises(eirl.DemonstrationError):
        eirl.mce_irl(eirl.GridWorld(eirl.GridMap.builtin("4x4")), demos)
    with pytest.raises(eirl.InvalidInputError):
        eirl.mce_irl(world, demos, features=np.ones((16, 2)))
    with pytest.raises(eirl.InvalidInputError):
        eirl.evd(world, np.zeros(64), np.zeros(64, dtype=np.int64) + 7)
    with pytest.raises(eirl.InvalidInputError, match="r2"):
        eirl.epic(world, np.arange(64.0), np.zeros(64))
    with pytest.raises(eirl.InvalidInputError):
        eirl.epic(world, np.arange(64.0), np.full(64, np.inf))
    # Divergence: a constant feature and a one-step demonstration nobody can match.
    with pytest.raises(eirl.SolverError, match="diverged"):
        eirl.mce_irl(world, eirl.Demonstrations.from_actions(world, ["R"]), features=np.ones((64, 1)), max_iter=10_000)
    # Not converging is reported, never silent.
    res = eirl.mce_irl(world, demos, max_iter=2, grad_tol=1e-12)
    assert res.status == "max_iterations" and res.iterations == 2


def test_cli_irl_method_mce(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    eirl.Demonstrations.from_actions(world, SAFE).save(tmp_path / "experts.mcap")
    assert (
        main(
            ["irl", str(tmp_path / "experts.mcap"), "--method", "mce", "--l2", "0.001", "--out", str(tmp_path / "irl")]
        )
        == 0
    )
    out = capsys.readouterr().out
    weights = json.loads((tmp_path / "irl" / "weights.json").read_text())
    assert weights["method"] == "mce" and weights["status"] == "converged" and len(weights["w"]) == 6
    assert weights["grad_norm"] <= 1e-6 and len(weights["history"]["grad_norm"]) == weights["iterations"] + 1
    assert "Maximum-causal-entropy IRL" in (tmp_path / "irl" / "report.md").read_text() and "gradient norm" in out
    # The weights plan as apprenticeship learning's do.
    assert (
        main(
            [
                "plan",
                "--method",
                "eirl",
                "--weights",
                str(tmp_path / "irl" / "weights.json"),
                "--out",
                str(tmp_path / "policy.json"),
                "--episodes",
                "30000",
            ]
        )
        == 0
    )
    plan = json.loads((tmp_path / "policy.json").read_text())
    assert plan["reached_goal"] and plan["steps"] == 14
    assert main(["irl", str(tmp_path / "experts.mcap"), "--method", "mce", "--grad-tol", "-1"]) == 2


def test_demo_irl_mce_reports_both_methods(tmp_path: Path) -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    eirl.Demonstrations.from_actions(world, SAFE).save(tmp_path / "experts.mcap")
    out = tmp_path / "out"
    assert (
        main(
            [
                "demo",
                "--out",
                str(out),
                "--quiet",
                "--demos",
                str(tmp_path / "experts.mcap"),
                "--irl",
                "mce",
                "--rollouts",
                "200",
                "--episodes",
                "20000",
            ]
        )
        == 0
    )
    results = json.loads((out / "results.json").read_text())
    assert results["settings"]["irl"] == "mce"
    assert results["mce"]["method"] == "mce" and len(results["mce"]["w"]) == 6
    cmp = results["irl_comparison"]
    assert set(cmp) == {"max-margin", "mce"}
    for c in cmp.values():
        assert c["steps"] == len(c["path"]) - 1
    md = (out / "report.md").read_text()
    assert "## IRL methods side by side" in md and "w (MCE)" in md
    assert f"ended **{results['mce']['status']}** after {results['mce']['iterations']} iterations" in md


def test_a_float32_policy_is_accepted_within_its_rounding() -> None:
    """Issue 22: a float32 softmax's rows sum to 1 only within float32 rounding (~1e-7), above
    the float64 check's 1e-9; such a policy is renormalised, not refused."""
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), wind=0.1)
    _, _, pi = eirl.soft_value_iteration(world, world.state_rewards(), horizon=30)
    logits = np.random.default_rng(1).normal(size=(world.n_states, 4)).astype(np.float32)
    pi32 = np.exp(logits) / np.exp(logits).sum(axis=1, keepdims=True)
    assert pi32.dtype == np.float32
    assert np.abs(pi32.astype(np.float64).sum(axis=1) - 1).max() > 1e-9  # the case at hand
    pi64 = pi32.astype(np.float64)
    pi64 /= pi64.sum(axis=1, keepdims=True)
    for horizon in (None, 30):
        got = eirl.state_occupancy(world, pi32, horizon=horizon)
        assert np.allclose(got, eirl.state_occupancy(world, pi64, horizon=horizon), rtol=1e-12, atol=1e-12)
    assert np.allclose(
        eirl.state_occupancy(world, pi[0].astype(np.float32), horizon=30),
        eirl.state_occupancy(world, pi[0], horizon=30),
        atol=1e-5,
    )
    # Rows far from a distribution are still refused, in float32 too.
    bad = pi32.copy()
    bad[3] = [0.5, 0.5, 0.5, 0.5]
    with pytest.raises(eirl.InvalidInputError, match="distribution"):
        eirl.state_occupancy(world, bad)
