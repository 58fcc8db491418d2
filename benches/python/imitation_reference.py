"""Reference numbers from ``imitation``'s finite-horizon MCE functions, for ``tests/test_mce.py``.

``imitation`` pins an old Gymnasium, so it lives in its own virtual environment, not in EIRL's
dependencies::

    bash benches/python/setup_imitation.sh          # .venv-imitation: imitation + the eirl wheel
    .venv-imitation/bin/python benches/python/imitation_reference.py   # writes the JSON below

The script runs ``imitation.algorithms.mce_irl.mce_partition_fh`` and
``mce_occupancy_measures`` on EIRL's own transition model, rewritten in ``imitation``'s
conventions, and stores their raw outputs with the versions used in
``tests/fixtures/mce/imitation_reference.json``. The test maps them back exactly.

How the conventions map. ``imitation`` pays ``R(s)`` in the state occupied, has no terminal
states, and ends with ``Q_{H'-1}(s, a) = R(s)`` (so ``V_{H'-1} = R + log 4``). EIRL pays ``r(s')``
on entering ``s'``, absorbs terminal states with ``V = 0``, and starts from ``V_H = 0``. On the
model with one extra absorbing sink ``z`` (every action of a terminal state leads to ``z``), with
``R(s) = r(s)/γ`` on the map's states, ``R(z) = −log(4)/γ`` and horizon ``H' = H + 1``, one has
exactly, for ``t = 0 … H−1`` and every state ``s`` of the map,

- ``V'_t(s) = V_t(s) + r(s)/γ + γ^{H−t} log 4`` and ``Q'_t(s, a) = Q_t(s, a) + r(s)/γ + γ^{H−t} log 4``
  (``s`` non-terminal), ``π'_t = π_t``;
- ``Σ_{t=0}^{H} γ^t D'_t(s) = D(s)``, EIRL's occupancy (``imitation``'s ``Dcum`` adds one more
  step, ``γ^{H+1} D'_{H+1}``, taken under its uniform last policy).
"""

from __future__ import annotations

import json
import math
import platform
import sys
from pathlib import Path
from typing import Any

import eirl
import numpy as np

OUT = Path(__file__).resolve().parents[2] / "tests" / "fixtures" / "mce" / "imitation_reference.json"

#: The cases: a map, its dynamics, the discount and EIRL's horizon H.
CASES: list[dict[str, Any]] = [
    {
        "name": "4x4-slippery-windy",
        "map": "4x4",
        "is_slippery": True,
        "success_rate": 1 / 3,
        "wind": 0.1,
        "gamma": 0.9,
        "horizon": 12,
    },
    {
        "name": "8x8-windy",
        "map": "8x8",
        "is_slippery": False,
        "success_rate": 1.0,
        "wind": 0.2,
        "gamma": 0.95,
        "horizon": 6,
    },
    {
        "name": "8x8-slippery",
        "map": "8x8",
        "is_slippery": True,
        "success_rate": 0.8,
        "wind": 0.0,
        "gamma": 1.0,
        "horizon": 4,
    },
]

#: Reward weights on ``eirl.default_features`` (level 0, level 1, level >= 2, hole, goal, distance).
W = np.array([0.1, -0.2, -0.6, -2.0, 3.0, -0.7])


def world_of(case: dict[str, Any]) -> eirl.GridWorld:
    return eirl.GridWorld(
        eirl.GridMap.builtin(case["map"]),
        is_slippery=case["is_slippery"],
        success_rate=case["success_rate"],
        wind=case["wind"],
    )


def reward_of(world: eirl.GridWorld) -> np.ndarray:
    return np.asarray(eirl.default_features(world.map) @ W, dtype=np.float64)


def augmented(world: eirl.GridWorld, r: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(T', R', start distribution)`` of the model with the sink (see the module docs)."""
    p = world.transition_matrix()
    n = world.n_states
    grid = world.map
    terminal = [grid.tile(s) in ("H", "G") for s in range(n)]
    t = np.zeros((n + 1, 4, n + 1))
    t[:n, :, :n] = p
    for s in range(n):
        if terminal[s]:
            t[s, :, :] = 0.0
            t[s, :, n] = 1.0
    t[n, :, n] = 1.0
    reward = np.append(r / gamma, -math.log(4.0) / gamma)
    start = np.zeros(n + 1)
    start[grid.start] = 1.0
    return t, reward, start


def main() -> int:
    import imitation
    import scipy
    import seals
    from imitation.algorithms import mce_irl
    from seals import base_envs

    cases = []
    for case in CASES:
        world = world_of(case)
        r = reward_of(world)
        t, reward, start = augmented(world, r, case["gamma"])
        env = base_envs.TabularModelMDP(
            transition_matrix=t, reward_matrix=reward, horizon=case["horizon"] + 1, initial_state_dist=start
        )
        v, q, pi = mce_irl.mce_partition_fh(env, reward=reward, discount=case["gamma"])
        d, dcum = mce_irl.mce_occupancy_measures(env, reward=reward, pi=pi, discount=case["gamma"])
        rec = dict(case, state_reward=r.tolist(), V=v.tolist(), pi=pi.tolist(), D=d.tolist(), Dcum=dcum.tolist())
        if case["map"] == "4x4":  # Q = V + log π; stored for one case to keep the file small
            rec["Q"] = q.tolist()
        cases.append(rec)
    doc = {
        "produced_by": "benches/python/imitation_reference.py",
        "versions": {
            "imitation": imitation.__version__,
            "seals": seals.__version__,
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "eirl": eirl.__version__,
            "python": platform.python_version(),
        },
        "weights": W.tolist(),
        "cases": cases,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc, separators=(",", ":")) + "\n", encoding="utf-8")
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
