"""Sizes derived from a caller's numbers (issue 22): a horizon or a seed range too large for
memory is a typed error naming the size, before anything is allocated — never an allocation
abort or a "capacity overflow" panic (ARCHITECTURE.md, "Size policy")."""

from __future__ import annotations

import eirl
import numpy as np
import pytest
from eirl import _eirl


@pytest.fixture(scope="module")
def world() -> eirl.GridWorld:
    return eirl.GridWorld(eirl.GridMap.builtin("8x8"))


@pytest.mark.parametrize("horizon", [10**7, 10**12, 2**63, 2**64 - 1])
def test_soft_value_iteration_horizon_too_large(world: eirl.GridWorld, horizon: int) -> None:
    with pytest.raises(eirl.TooLargeError, match="horizon"):
        eirl.soft_value_iteration(world, world.state_rewards(), horizon=horizon)


@pytest.mark.parametrize("horizon", [10**7, 10**12])
def test_mce_irl_horizon_too_large(world: eirl.GridWorld, horizon: int) -> None:
    demos = eirl.Demonstrations.from_actions(world, ["RRDD"])
    with pytest.raises(eirl.TooLargeError, match="horizon"):
        eirl.mce_irl(world, demos, horizon=horizon)


def test_a_horizon_that_fits_still_solves(world: eirl.GridWorld) -> None:
    v, q, pi = eirl.soft_value_iteration(world, world.state_rewards(), horizon=1000)
    assert v.shape == (1000, 64) and q.shape == pi.shape == (1000, 64, 4)
    d = eirl.state_occupancy(world, pi, horizon=1000)
    assert d.shape == (64,) and np.isfinite(d).all()


def test_time_indexed_policy_of_a_huge_horizon_is_a_shape_error(world: eirl.GridWorld) -> None:
    # H × S × 4 for a horizon near 2**62 wrapped in 64 bits; now it is simply the wrong shape.
    with pytest.raises(eirl.EirlError, match="probabilities"):
        eirl.state_occupancy(world, np.full((2, 64, 4), 0.25), horizon=2**62)


def test_a_seed_range_of_every_u64_is_a_typed_error() -> None:
    with pytest.raises(eirl.InvalidInputError, match="18446744073709551616 maps"):
        _eirl.transfer_expand("random:8:0.8:0-18446744073709551615")
    assert _eirl.transfer_expand("random:8:0.8:18446744073709551615") == ["random:8:0.8:18446744073709551615"]
    with pytest.raises(eirl.InvalidInputError, match="at most 100000"):
        _eirl.transfer_expand("random:8:0.8:0-100000")
