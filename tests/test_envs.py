"""``eirl.envs``: the Gymnasium environment over the Rust grid world."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import eirl  # noqa: E402
from eirl import envs  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402


@pytest.fixture(autouse=True)
def _headless(monkeypatch: pytest.MonkeyPatch) -> None:
    """No display in CI: pygame draws the ``human`` mode into a dummy video driver."""
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")


KWARGS = [
    {},
    {"wind": 0.2},
    {"map_name": "4x4", "is_slippery": True, "wind": 0.1},
    {"desc": ["SFFH", "FHFF", "FFFG"], "is_slippery": True, "success_rate": 0.8, "reward_schedule": (100, -10, -1)},
]


@pytest.mark.parametrize("kwargs", KWARGS)
def test_check_env_passes(kwargs: dict) -> None:  # type: ignore[type-arg]
    env = gym.make(envs.ENV_ID, **kwargs)
    check_env(env.unwrapped)
    env.close()


@pytest.mark.filterwarnings("ignore:.*is different from the unwrapped version")
def test_check_env_passes_through_gymnasium_make() -> None:
    env = gym.make(envs.ENV_ID, wind=0.1, render_mode="rgb_array")
    check_env(env)
    env.close()


def test_registered_once_and_importing_twice_is_harmless() -> None:
    import importlib

    assert envs.ENV_ID in gym.registry
    importlib.reload(envs)
    assert gym.registry[envs.ENV_ID].entry_point == "eirl.envs:WindyFrozenLakeEnv"


def test_import_eirl_does_not_import_gymnasium() -> None:
    code = "import sys, eirl; assert 'gymnasium' not in sys.modules, 'gymnasium imported'; print('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_spaces_and_defaults() -> None:
    env = gym.make(envs.ENV_ID)
    u = env.unwrapped
    assert u.observation_space == gym.spaces.Discrete(64)
    assert u.action_space == gym.spaces.Discrete(4)
    assert u.world.max_steps == 200
    assert u.desc.shape == (8, 8) and u.desc[0, 0] == b"S"
    obs, info = env.reset(seed=0)
    assert obs == 0 and info == {"prob": 1.0}
    obs, reward, terminated, truncated, info = env.step(2)
    assert (obs, reward, terminated, truncated) == (1, 0.0, False, False)
    assert info == {"prob": 1.0, "deviated": False, "pushed": None}
    env.close()


def test_the_map_and_dynamics_reach_the_world() -> None:
    m = eirl.GridMap.random(16, p=0.8, seed=3)
    env = envs.WindyFrozenLakeEnv(map=m, is_slippery=True, success_rate=0.5, wind=0.3, max_episode_steps=7)
    w = env.world
    assert (w.map, w.is_slippery, w.success_rate, w.wind, w.max_steps) == (m, True, 0.5, 0.3, 7)
    expected = eirl.GridWorld(m, is_slippery=True, success_rate=0.5, wind=0.3)
    np.testing.assert_array_equal(w.transition_matrix(), expected.transition_matrix())
    # The step limit truncates exactly: LEFT at the start cell of a wind-free map stays put.
    env = envs.WindyFrozenLakeEnv(map=m, max_episode_steps=7)
    env.reset(seed=0)
    assert [env.step(0)[3] for _ in range(7)] == [False] * 6 + [True]


def test_deterministic_episodes_match_frozenlake() -> None:
    ours = gym.make(envs.ENV_ID, map_name="4x4", reward_schedule=(100, -10, -1))
    theirs = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=False, reward_schedule=(100, -10, -1))
    rng = np.random.default_rng(0)
    for episode in range(50):
        assert ours.reset(seed=episode)[0] == theirs.reset(seed=episode)[0]
        while True:
            a = int(rng.integers(4))
            o1, r1, te1, tr1, _ = ours.step(a)
            o2, r2, te2, tr2, _ = theirs.step(a)
            assert (o1, r1, te1, tr1) == (o2, r2, te2, tr2)
            if te1 or tr1:
                break


def rollout(env: gym.Env, seed: int, steps: int = 300) -> list[tuple[int, float, bool, bool]]:  # type: ignore[type-arg]
    out = []
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        out.append((obs, float(reward), terminated, truncated))
        if terminated or truncated:
            env.reset()
    return out


def test_seeding_is_reproducible() -> None:
    a = gym.make(envs.ENV_ID, is_slippery=True, wind=0.2)
    b = gym.make(envs.ENV_ID, is_slippery=True, wind=0.2)
    assert rollout(a, 11) == rollout(b, 11)
    assert rollout(a, 11) != rollout(a, 12)
    # Reseeding resets both streams: the Rust one and np_random.
    a.reset(seed=4)
    first = [a.step(1)[0] for _ in range(20)]
    draw = a.unwrapped.np_random.random()
    a.reset(seed=4)
    assert [a.step(1)[0] for _ in range(20)] == first
    assert a.unwrapped.np_random.random() == draw


def test_unseeded_envs_differ() -> None:
    runs = set()
    for _ in range(5):
        env = gym.make(envs.ENV_ID, is_slippery=True, wind=0.3)
        env.reset()
        runs.add(tuple(env.step(2)[0] for _ in range(30)))
    assert len(runs) > 1


def test_ansi_render() -> None:
    env = gym.make(envs.ENV_ID, map_name="4x4", render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert isinstance(text, str)
    assert len(text.strip("\n").splitlines()) == 4
    env.step(2)
    text = env.render()
    assert text.splitlines()[0] == "  (Right)"
    assert "\x1b[41mF" in text.splitlines()[1]  # the agent's cell, highlighted as in Gymnasium


@pytest.mark.parametrize(("map_name", "shape"), [("4x4", (256, 256, 3)), ("8x8", (512, 512, 3))])
def test_rgb_array_render(map_name: str, shape: tuple[int, int, int]) -> None:
    env = gym.make(envs.ENV_ID, map_name=map_name, render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert isinstance(img, np.ndarray) and img.dtype == np.uint8 and img.shape == shape
    c = shape[0] // int(map_name[0])
    agent = img[c // 2, c // 2]
    np.testing.assert_array_equal(agent, envs.AGENT_COLOR)
    np.testing.assert_array_equal(img[-c // 2, -c // 2], envs.COLORS["G"])
    # One step right: the marker moves one cell right.
    env.step(2)
    img2 = env.render()
    np.testing.assert_array_equal(img2[c // 2, c + c // 2], envs.AGENT_COLOR)
    np.testing.assert_array_equal(img2[c // 2, c // 2], envs.COLORS["S"])


def test_rgb_array_of_a_large_map_stays_small() -> None:
    env = envs.WindyFrozenLakeEnv(map=eirl.GridMap.random(1024, seed=0), render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render().shape == (1024, 1024, 3)
    assert envs.WindyFrozenLakeEnv(cell_size=10, render_mode="rgb_array").rgb_array().shape == (80, 80, 3)


def test_human_render_with_pygame() -> None:
    pytest.importorskip("pygame")
    env = gym.make(envs.ENV_ID, map_name="4x4", render_mode="human")
    env.reset(seed=0)
    assert env.render() is None
    env.step(2)
    env.close()


def test_bad_arguments() -> None:
    with pytest.raises(eirl.MapError):
        envs.WindyFrozenLakeEnv(map_name="5x5")
    with pytest.raises(eirl.MapError, match="'X'"):
        envs.WindyFrozenLakeEnv(desc=["SFX", "FFG"])
    with pytest.raises(eirl.InvalidInputError, match="not both"):
        envs.WindyFrozenLakeEnv(desc=["SG"], map=eirl.GridMap.builtin("4x4"))
    with pytest.raises(eirl.InvalidInputError, match="render_mode"):
        envs.WindyFrozenLakeEnv(render_mode="video")
    with pytest.raises(eirl.GridWorldError, match="wind"):
        envs.WindyFrozenLakeEnv(wind=2.0)
    with pytest.raises(eirl.InvalidInputError, match="three values"):
        envs.WindyFrozenLakeEnv(reward_schedule=(1.0, 0.0))  # type: ignore[arg-type]
    env = envs.WindyFrozenLakeEnv()
    env.reset(seed=0)
    with pytest.raises(eirl.GridWorldError, match="invalid action 4"):
        env.step(4)
    for e in (eirl.MapError, eirl.GridWorldError, eirl.InvalidInputError):
        assert issubclass(e, ValueError) and issubclass(e, eirl.EirlError)
