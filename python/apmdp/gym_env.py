"""A Gymnasium environment for apmdp's worlds and tasks: ``apmdp/GridWorld-v0``.

The agent moves in a world (six actions, the world's slip model); the observation is the
cell and the state of the task's planning automaton, so the task is Markovian in the
observation. Rewards are the paper's (on the state reached): ``goal_reward`` (+100) when
the automaton reaches its accepting state (the episode terminates: task done),
``fail_reward`` (-100) when it reaches its rejecting state (terminates: task failed), and
``step_reward`` (-1) otherwise. ``pip install 'apmdp[gym]'``.

Example:
    >>> import gymnasium as gym
    >>> env = gym.make("apmdp.gym_env:apmdp/GridWorld-v0", world="drone",
    ...                task="!landmark_2 U blue_room")  # doctest: +SKIP
    >>> obs, info = env.reset(seed=0)  # doctest: +SKIP
    >>> obs  # doctest: +SKIP
    {'cell': array([1, 1, 1]), 'automaton': 0}

``gym.make("apmdp.gym_env:apmdp/GridWorld-v0", ...)`` imports this module (which registers
the id) and makes the environment; after ``import apmdp.gym_env`` the plain id works too.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from apmdp.viz._deps import require

require("gymnasium", "gym")

import gymnasium  # noqa: E402
from gymnasium import spaces  # noqa: E402

from apmdp.env.actions import ACTIONS, SLIP_ALTERNATIVES  # noqa: E402
from apmdp.env.world import World  # noqa: E402
from apmdp.errors import InvalidArgumentError  # noqa: E402

__all__ = ["ENV_ID", "GridWorldEnv", "register"]

#: The registered id.
ENV_ID = "apmdp/GridWorld-v0"
#: Episode step limit of the registered environment (a TimeLimit truncates).
MAX_EPISODE_STEPS = 500


def _world(world: World | str) -> World:
    if isinstance(world, str):
        from apmdp.cli_plan import resolve_world

        return resolve_world(world)
    return world


class GridWorldEnv(gymnasium.Env[dict[str, Any], np.int64]):
    """A task in a world as a Gymnasium environment.

    Args:
        world: A world, or the name of a built-in world / path of a world file.
        task: The task as LTL text, an :class:`apmdp.ltl.Formula` or a
            :class:`~apmdp.plan.task.Task` for the world (default: the red room).
        command: An English command instead of ``task`` (needs ``apmdp[lang]``).
        slip: Slip probability (default: the world's own).
        start: Start cell (default: the world's); ignored with ``random_start``.
        random_start: Start every episode in a random free cell where the task is neither
            done nor failed yet.
        step_reward: Reward of an ordinary step.
        goal_reward: Reward of the step that completes the task.
        fail_reward: Reward of the step that makes the task fail.
        render_mode: ``"ansi"`` (text of the current layer) or ``"rgb_array"`` (a 3D
            picture; needs ``apmdp[viz]``) or None.

    Raises:
        InvalidArgumentError: On a bad option, or a fixed start where the task is already
            done or failed.
        UnknownPropositionError: If the task names a place the world lacks.
        UnsupportedTaskError: For recurrence tasks (``G F a``), which have no finite goal.
    """

    metadata: dict[str, Any] = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}  # noqa: RUF012

    def __init__(
        self,
        world: World | str = "e1",
        task: Any = None,
        *,
        command: str | None = None,
        slip: float | None = None,
        start: Any = None,
        random_start: bool = False,
        step_reward: float = -1.0,
        goal_reward: float = 100.0,
        fail_reward: float = -100.0,
        render_mode: str | None = None,
    ) -> None:
        from apmdp.plan.task import build_task

        self.world = _world(world)
        if command is not None and task is not None:
            raise InvalidArgumentError("give either task= or command=, not both")
        if command is not None:
            from apmdp.lang import translate

            task = translate(command, propositions=sorted(self.world.places)).ltl
        if task is None:
            task = "F red_room"
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InvalidArgumentError(
                f"render_mode is {render_mode!r}; expected one of {self.metadata['render_modes']}"
            )
        self.render_mode = render_mode
        s = float(self.world.slip if slip is None else slip)
        if not 0.0 <= s < 1.0:
            raise InvalidArgumentError(f"slip is {slip!r}; expected a probability in [0, 1)")
        self.slip = s
        self.rewards = (float(step_reward), float(goal_reward), float(fail_reward))
        #: The task, built once for the world (:func:`apmdp.task`).
        self.task = build_task(self.world, task)
        self.formula = self.task.formula
        self.automaton = self.task.automaton
        self.automaton.require_supported()
        self._delta = self.task.delta
        self._letter = self.task.letter_of_cell
        self._succ = np.asarray(self.world.successor_table())
        self._cells = self.world.free_cells()
        self._terminal = {
            int(q) for q in (self.task.accepting, self.task.rejecting) if q is not None
        }
        q_first = self._delta[self.task.q0, self._letter]
        self._startable = np.flatnonzero(
            ~np.isin(q_first, np.array(sorted(self._terminal), dtype=np.int64))
        )
        self.random_start = bool(random_start)
        cell = self.world.start if start is None else tuple(int(v) for v in start)
        self._start = self.world.index_of(cell)
        if not self.random_start and int(q_first[self._start]) in self._terminal:
            done = int(q_first[self._start]) == self.task.accepting
            raise InvalidArgumentError(
                f"the task {self.task} is already {'done' if done else 'failed'} at the "
                f"start {tuple(cell)}: an episode would have no step"
            )
        if self.random_start and self._startable.size == 0:
            raise InvalidArgumentError(f"no cell of the world can start the task {self.task}")
        nx, ny, nz = self.world.shape
        self.observation_space = spaces.Dict(
            {
                "cell": spaces.MultiDiscrete([nx, ny, nz], start=[1, 1, 1]),
                "automaton": spaces.Discrete(self.task.n_states),
            }
        )
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._i = self._start
        self._q = self.task.q_after(self._start)
        self._trail: list[int] = [self._start]

    # -- gymnasium API ---------------------------------------------------------------------
    def _obs(self) -> dict[str, Any]:
        return {"cell": self._cells[self._i].astype(np.int64), "automaton": self._q}

    def _info(self) -> dict[str, Any]:
        return {
            "cell": tuple(int(v) for v in self._cells[self._i]),
            "is_success": self._q == self.task.accepting,
            "failed": self._q == self.task.rejecting,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start an episode (at the start cell, or a random one with ``random_start``)."""
        super().reset(seed=seed)
        if self.random_start:
            self._i = int(self._startable[self.np_random.integers(self._startable.size)])
        else:
            self._i = self._start
        self._q = self.task.q_after(self._i)
        self._trail = [self._i]
        return self._obs(), self._info()

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """Move (possibly slipping), read the new cell's label, reward by the task."""
        if not self.action_space.contains(action):
            raise InvalidArgumentError(f"action {action!r} is not in 0..{len(ACTIONS) - 1}")
        if self._q in self._terminal:
            raise InvalidArgumentError("the episode is over: call reset() first")
        a = int(action)
        if self.slip > 0 and self.np_random.random() < self.slip:
            alts = SLIP_ALTERNATIVES[a]
            a = alts[int(self.np_random.integers(len(alts)))]
        self._i = int(self._succ[self._i, a])
        self._q = int(self._delta[self._q, self._letter[self._i]])
        self._trail.append(self._i)
        step_r, goal_r, fail_r = self.rewards
        if self._q == self.task.accepting:
            reward, terminated = goal_r, True
        elif self._q == self.task.rejecting:
            reward, terminated = fail_r, True
        else:
            reward, terminated = step_r, False
        return self._obs(), reward, terminated, False, self._info()

    def render(self) -> Any:
        """``"ansi"``: the current layer as text; ``"rgb_array"``: a 3D picture."""
        if self.render_mode == "ansi":
            return self._ansi()
        if self.render_mode == "rgb_array":
            from apmdp.viz.png import figure_bytes, plan_figure

            cells = [(int(c[0]), int(c[1]), int(c[2])) for c in self._cells[self._trail]]
            fig = plan_figure(self.world, cells, title=self.task.text, size=(6, 5))
            from io import BytesIO

            from PIL import Image

            img = Image.open(BytesIO(figure_bytes(fig, dpi=60))).convert("RGB")
            return np.asarray(img)
        return None

    def _ansi(self) -> str:
        x, y, z = (int(v) for v in self._cells[self._i])
        grid = np.asarray(self.world.room_grid)[z - 1]
        rows = []
        for yy in range(grid.shape[0], 0, -1):
            row = []
            for xx in range(1, grid.shape[1] + 1):
                if (xx, yy) == (x, y):
                    row.append("@")
                elif grid[yy - 1, xx - 1] == 0:
                    row.append("#")
                else:
                    row.append(".")
            rows.append("".join(row))
        head = f"z={z} cell=({x}, {y}, {z}) automaton={self._q} task={self.task}"
        return head + "\n" + "\n".join(rows) + "\n"


def register() -> None:
    """Register ``apmdp/GridWorld-v0`` with gymnasium (idempotent)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="apmdp.gym_env:GridWorldEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
        )


register()
