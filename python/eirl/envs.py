"""A Gymnasium environment over the Rust windy grid world.

Importing this module registers ``eirl/WindyFrozenLake-v0``::

    import gymnasium as gym
    import eirl.envs  # noqa: F401  (registers the id)

    env = gym.make("eirl/WindyFrozenLake-v0", map_name="8x8", wind=0.1, render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(2)

The dynamics, rewards and step limit are those of :class:`eirl.GridWorld` (the exact Rust model is
the single source of truth), so with ``wind=0`` the environment behaves as Gymnasium's
``FrozenLake-v1`` with the same map, ``is_slippery``, ``success_rate`` and ``reward_schedule``.
The step limit is enforced by the world itself (``max_episode_steps``, default 100 on maps of at
most 16 cells, 200 up to 64 cells, else 2 x cells), so the registration adds no ``TimeLimit``.

This module needs ``gymnasium`` (``pip install eirl[gym]``); ``import eirl`` does not. The
``human`` render mode also needs ``pygame``, imported only when that mode is used.
"""

from __future__ import annotations

import importlib.util
import os
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from ._eirl import GridMap, GridWorld, InvalidInputError

__all__ = ["ENV_ID", "WindyFrozenLakeEnv"]

#: The id under which :class:`WindyFrozenLakeEnv` is registered.
ENV_ID = "eirl/WindyFrozenLake-v0"

#: RGB colours of the ``rgb_array`` image, by tile.
COLORS: dict[str, tuple[int, int, int]] = {
    "S": (180, 215, 240),  # frozen, slightly darker: the start
    "F": (205, 232, 250),  # frozen ice
    "H": (25, 45, 90),  # hole
    "G": (60, 170, 80),  # goal
}
AGENT_COLOR = (220, 40, 40)
GRID_COLOR = (140, 165, 185)

_ACTION_NAMES = ("Left", "Down", "Right", "Up")

#: ``human`` is offered only where pygame is installed (it is imported when first used).
_RENDER_MODES = ["ansi", "rgb_array"] + (["human"] if importlib.util.find_spec("pygame") is not None else [])


class WindyFrozenLakeEnv(gym.Env[Any, Any]):
    """FrozenLake with optional wind, backed by :class:`eirl.GridWorld`.

    Args:
        map_name: a built-in map, ``"4x4"`` or ``"8x8"``; used when neither ``desc`` nor ``map``
            is given.
        desc: rows of ``S F H G`` (Gymnasium's ``desc``), instead of ``map_name``.
        map: a :class:`eirl.GridMap`, instead of ``map_name``.
        is_slippery: whether moves slip (Gymnasium semantics).
        success_rate: probability of the intended move when slippery (Gymnasium: 1/3).
        wind: probability of a push to a uniformly chosen neighbour after each move.
        reward_schedule: rewards for entering a goal, a hole and a frozen cell.
        max_episode_steps: the step limit; ``None`` gives the world's default (200 on 8x8).
        render_mode: ``None``, ``"ansi"`` (coloured text with the agent highlighted),
            ``"rgb_array"`` or ``"human"`` (a pygame window; offered only when pygame is
            installed).
        cell_size: pixels per cell in images; ``None`` picks ``512 // max(rows, cols)`` clipped to
            ``[1, 64]`` (Gymnasium's 512-pixel window).

    Observations and actions are ``Discrete``: state ``row * cols + col``; actions
    ``0 LEFT, 1 DOWN, 2 RIGHT, 3 UP``. ``info`` holds ``prob`` (the model probability of the
    transition) and, after a step, ``deviated`` (a slip or a wind push moved the agent elsewhere)
    and ``pushed`` (the direction the wind pushed it after its move, or None).

    Seeding: ``reset(seed=s)`` seeds ``np_random`` with ``s`` and the Rust random stream with a
    number drawn from it, so the same seed gives the same episode; ``reset()`` without a seed
    continues both streams (the very first unseeded reset draws the Rust seed from a freshly,
    randomly seeded ``np_random``).
    """

    metadata: dict[str, Any] = {"render_modes": _RENDER_MODES, "render_fps": 4}  # noqa: RUF012

    def __init__(
        self,
        map_name: str = "8x8",
        desc: list[str] | None = None,
        map: GridMap | None = None,
        is_slippery: bool = False,
        success_rate: float = 1.0 / 3.0,
        wind: float = 0.0,
        reward_schedule: tuple[float, float, float] = (1.0, 0.0, 0.0),
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        cell_size: int | None = None,
    ) -> None:
        if desc is not None and map is not None:
            raise InvalidInputError("give a map as `desc` or as `map`, not both")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InvalidInputError(
                f"unknown render_mode {render_mode!r}: use one of {self.metadata['render_modes']} or None"
            )
        if map is None:
            map = GridMap.from_rows([str(r) for r in desc]) if desc is not None else GridMap.builtin(map_name)
        schedule = tuple(float(x) for x in reward_schedule)
        if len(schedule) != 3:
            raise InvalidInputError(f"reward_schedule {reward_schedule!r} must have three values: (goal, hole, frozen)")
        self.world = GridWorld(
            map,
            is_slippery=is_slippery,
            success_rate=success_rate,
            wind=wind,
            reward=(schedule[0], schedule[1], schedule[2]),
            max_steps=max_episode_steps,
        )
        self.map = map
        self.nrow, self.ncol = map.rows, map.cols
        self.desc = np.asarray(map.to_rows(), dtype="c")
        self.observation_space = spaces.Discrete(map.n_states)
        self.action_space = spaces.Discrete(4)
        self.reward_range = (min(schedule), max(schedule))
        self.render_mode = render_mode
        if cell_size is None:
            cell_size = min(64, max(1, 512 // max(self.nrow, self.ncol)))
        if cell_size < 1:
            raise InvalidInputError(f"cell_size {cell_size} must be at least 1")
        self.cell_size = int(cell_size)
        self.s = map.start
        self.lastaction: int | None = None
        self._seeded = False
        self._tiles = np.frombuffer("".join(map.to_rows()).encode(), dtype=np.uint8).reshape(self.nrow, self.ncol)
        self._window: Any = None
        self._clock: Any = None

    # ---- the Gymnasium API --------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[int, dict[str, Any]]:
        """Starts an episode at the start cell; see the class docstring for seeding."""
        super().reset(seed=seed, options=options)
        rust_seed: int | None = None
        if seed is not None or not self._seeded:
            rust_seed = int(self.np_random.integers(0, 2**63 - 1))
            self._seeded = True
        obs, info = self.world.reset(seed=rust_seed)
        self.s = int(obs)
        self.lastaction = None
        if self.render_mode == "human":
            self.render()
        return self.s, dict(info)

    def step(self, action: int) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        """Takes ``action`` (0 LEFT, 1 DOWN, 2 RIGHT, 3 UP)."""
        obs, reward, terminated, truncated, info = self.world.step(int(action))
        self.s = int(obs)
        self.lastaction = int(action)
        if self.render_mode == "human":
            self.render()
        return self.s, float(reward), bool(terminated), bool(truncated), dict(info)

    def render(self) -> Any:
        """Renders according to ``render_mode``: text, an RGB array, or a pygame window."""
        if self.render_mode is None:
            gym.logger.warn("calling render() without a render_mode; pass render_mode='ansi', 'rgb_array' or 'human'")
            return None
        if self.render_mode == "ansi":
            return self._render_text()
        if self.render_mode == "rgb_array":
            return self.rgb_array()
        self._render_human()
        return None

    def close(self) -> None:
        """Closes the pygame window, if one was opened."""
        if self._window is not None:
            import pygame

            pygame.display.quit()
            pygame.quit()
            self._window = None
            self._clock = None

    # ---- drawing ------------------------------------------------------------------------------

    def _render_text(self) -> str:
        head = f"  ({_ACTION_NAMES[self.lastaction]})\n" if self.lastaction is not None else "\n"
        return head + self.map.render(agent=self.s, color=True)

    def rgb_array(self) -> npt.NDArray[np.uint8]:
        """The map as an ``(rows * cell, cols * cell, 3)`` uint8 image with the agent as a red disc."""
        c = self.cell_size
        palette = np.zeros((256, 3), dtype=np.uint8)
        for ch, rgb in COLORS.items():
            palette[ord(ch)] = rgb
        cells = palette[self._tiles]  # (rows, cols, 3)
        img = np.repeat(np.repeat(cells, c, axis=0), c, axis=1)
        if c >= 4:
            img[::c, :] = GRID_COLOR
            img[:, ::c] = GRID_COLOR
        r, col = divmod(self.s, self.ncol)
        yy, xx = np.mgrid[0:c, 0:c]
        centre = (c - 1) / 2.0
        disc = (yy - centre) ** 2 + (xx - centre) ** 2 <= (0.35 * c) ** 2 if c >= 3 else np.ones((c, c), dtype=bool)
        img[r * c : (r + 1) * c, col * c : (col + 1) * c][disc] = AGENT_COLOR
        return img

    def _render_human(self) -> None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError as e:
            raise gym.error.DependencyNotInstalled(
                'pygame is not installed: run `pip install "eirl[gym]"` for render_mode="human"'
            ) from e
        img = self.rgb_array()
        height, width = img.shape[:2]
        if self._window is None:
            pygame.display.init()
            pygame.display.set_caption("Windy Frozen Lake")
            self._window = pygame.display.set_mode((width, height))
            self._clock = pygame.time.Clock()
        pygame.surfarray.blit_array(self._window, np.transpose(img, (1, 0, 2)))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.metadata["render_fps"])


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="eirl.envs:WindyFrozenLakeEnv")
