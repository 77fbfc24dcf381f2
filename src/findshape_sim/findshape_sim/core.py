"""The batched world: N FindShape worlds stepped together on arrays, with auto-reset.

    world = BatchedWorld(num_worlds=256, tasks=load_instructions("train").tasks, seed=0)
    obs = world.reset()                        # (N, A, V, V, C) uint8
    obs, rewards, terminated, truncated, info = world.step(actions)   # actions (N, A)

Each world owns a ``numpy.random.Generator`` spawned from the seed, so a world's episodes
do not depend on how many worlds run beside it. There is no global randomness.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import _kernels as K  # noqa: N812
from .config import ConfigError, WorldConfig
from .constants import BALL, BOX, NUM_ACTIONS, NUM_CHANNELS
from .tasks import Task

_NO_WORLDS = np.zeros(0, dtype=np.int64)

# From this many worlds up the kernels run on all cores (numba prange) unless told otherwise.
# Below it, thread start-up costs more than it saves; and where other work shares the cores
# (a training process), pass parallel=False: spinning worker threads starve it.
PARALLEL_THRESHOLD = 256


class ActionError(ValueError):
    """Actions of the wrong shape or out of range; the message names what was accepted."""


def check_actions(actions, num_worlds: int, num_agents: int) -> np.ndarray:
    """Return actions as an (N, A) int64 array or raise ActionError naming the bad value."""
    arr = np.asarray(actions)
    if arr.shape != (num_worlds, num_agents):
        raise ActionError(
            f"actions have shape {arr.shape}; expected ({num_worlds}, {num_agents}) "
            f"(worlds, agents)"
        )
    if arr.dtype.kind not in "iu":
        if arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)):
            arr = arr.astype(np.int64)
        else:
            raise ActionError(f"actions must be integers 0..{NUM_ACTIONS - 1}, got {arr.dtype}")
    bad = (arr < 0) | (arr >= NUM_ACTIONS)
    if bad.any():
        w, a = np.argwhere(bad)[0]
        raise ActionError(
            f"action {arr[w, a]} for world {w} agent {a} is out of range; accepted: "
            f"0..{NUM_ACTIONS - 1} (still, left, right, forward, pickup)"
        )
    return arr.astype(np.int64, copy=False)


class BatchedWorld:
    """N independent FindShape worlds.

    ``tasks`` is what episodes are drawn from (uniformly, per world, at each reset); or call
    ``set_task`` to pin one world's task. Worlds that end are reset inside ``step`` when
    ``auto_reset`` is on; ``info["done_worlds"]`` lists them and ``info["final_obs"]`` holds
    their last observations, so a truncated episode can be bootstrapped.
    """

    def __init__(
        self,
        num_worlds: int = 1,
        config: WorldConfig | None = None,
        tasks: Sequence[Task] = (),
        seed: int | None = None,
        auto_reset: bool = True,
        max_targets: int = 4,
        parallel: bool | None = None,
    ) -> None:
        if not isinstance(num_worlds, (int, np.integer)) or num_worlds < 1:
            raise ConfigError(f"num_worlds={num_worlds!r}: must be an integer >= 1")
        self.config = config or WorldConfig()
        self.num_worlds = int(num_worlds)
        self.auto_reset = auto_reset
        self.max_targets = max_targets
        self.tasks: list[Task] = []
        self._set_tasks(tasks)
        cfg = self.config
        n, s, a = self.num_worlds, cfg.size, cfg.num_agents
        self.grid = np.zeros((n, s, s), dtype=np.uint8)
        self.color = np.zeros((n, s, s), dtype=np.uint8)
        self.occupant = np.zeros((n, s, s), dtype=np.int16)
        self.pos = np.zeros((n, a, 2), dtype=np.int16)
        self.heading = np.zeros((n, a), dtype=np.uint8)
        # What every kernel reads first, in its order (the arrays are only changed in place).
        self._layout = (self.grid, self.color, self.occupant, self.pos, self.heading)
        self.targets = np.full((n, max_targets, 2), -1, dtype=np.int8)
        self.task_index = np.full(n, -1, dtype=np.int64)  # index into self.tasks, -1 if pinned
        self.world_tasks: list[Task | None] = [None] * n
        self.remaining = np.zeros(n, dtype=np.int32)
        self.steps = np.zeros(n, dtype=np.int32)
        self.obs = np.zeros((n, a, cfg.view_size, cfg.view_size, NUM_CHANNELS), dtype=np.uint8)
        self.terminated = np.zeros(n, dtype=np.bool_)
        self.truncated = np.zeros(n, dtype=np.bool_)
        self.rewards = np.zeros((n, a), dtype=np.float32)
        self.picked = np.zeros((n, a), dtype=np.int8)
        self.episode_return = np.zeros(n, dtype=np.float64)
        self.episode_target_pickups = np.zeros(n, dtype=np.int32)
        self.episode_pickups = np.zeros(n, dtype=np.int32)
        self._pinned: dict[int, Task] = {}
        self._reward_vec = cfg.rewards.as_array()
        self._all = np.arange(n, dtype=np.int64)
        self._action_shape = (n, a)
        self._n_uniforms = K.uniforms_per_reset(a, cfg.num_objects, max_targets)
        parallel = n >= PARALLEL_THRESHOLD if parallel is None else bool(parallel)
        self._advance_kernel = K.advance_parallel if parallel else K.advance_serial
        self._observe_kernel = K.observe_parallel if parallel else K.observe_serial
        self._reset_kernel = K.reset_parallel if parallel else K.reset_serial
        self._rngs = self._spawn(seed)

    # ------------------------------------------------------------------ tasks
    def _set_tasks(self, tasks: Sequence[Task]) -> None:
        tasks = list(tasks)
        for task in tasks:
            self._check_task(task)
        self.tasks = tasks
        self._task_table = np.full((max(len(tasks), 1), self.max_targets, 2), -1, dtype=np.int8)
        for i, task in enumerate(tasks):
            self._task_table[i] = _target_rows(task, self.max_targets)

    def check_task(self, task: Task) -> None:
        """Raise ConfigError if ``task`` cannot be played in this world (too many targets,
        or targets of a shape the world does not hold enough of)."""
        self._check_task(task)

    def _check_task(self, task: Task) -> None:
        if not isinstance(task, Task):
            raise TypeError(f"expected a Task, got {type(task).__name__}")
        if len(task.targets) > self.max_targets:
            task = task.compact()  # any set of kinds fits in one row per colour
        if len(task.targets) > self.max_targets:
            raise ConfigError(
                f"task {task.instruction!r} needs {len(task.targets)} targets; "
                f"this world accepts at most {self.max_targets}"
            )
        if len(task.targets) > self.config.num_objects:
            raise ConfigError(
                f"task {task.instruction!r} has {len(task.targets)} targets but the world "
                f"holds only {self.config.num_objects} objects"
            )
        for shape, name, have in (
            (BALL, "ball", self.config.num_balls),
            (BOX, "box", self.config.num_boxes),
        ):
            need = sum(t.shape == shape for t in task.targets)
            if need > have:
                raise ConfigError(
                    f"task {task.instruction!r} names {need} {name} target(s) but the world "
                    f"holds num_{name}{'es' if name == 'box' else 's'}={have}"
                )

    def set_tasks(self, tasks: Sequence[Task]) -> None:
        """Replace the task pool (takes effect at each world's next reset)."""
        self._set_tasks(tasks)

    def retask(self, world: int, task: Task) -> int:
        """Give ``world`` a new task now, keeping its grid, agents and step count; pins it
        for later resets. Returns how many of its objects the new task asks for."""
        self._check_task(task)
        self._pinned[world] = task
        self.world_tasks[world] = task
        self.targets[world] = _target_rows(task, self.max_targets)
        objects = (self.grid[world] == BALL) | (self.grid[world] == BOX)
        colors, shapes = self.color[world][objects], self.grid[world][objects]
        left = sum(task.matches(int(c), int(s)) for c, s in zip(colors, shapes, strict=True))
        self.remaining[world] = left
        return int(left)

    def set_task(self, world: int, task: Task | None, reset: bool = True) -> None:
        """Pin ``task`` on one world (None unpins); by default reset that world now."""
        if task is None:
            self._pinned.pop(world, None)
        else:
            self._check_task(task)
            self._pinned[world] = task
        if reset:
            self.reset_worlds(np.array([world]))

    # ------------------------------------------------------------------ reset
    def _spawn(self, seed: int | None) -> list[np.random.Generator]:
        children = np.random.SeedSequence(seed).spawn(self.num_worlds)
        return [np.random.Generator(np.random.PCG64(c)) for c in children]

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Reset every world; a seed re-seeds every world's generator."""
        if seed is not None:
            self._rngs = self._spawn(seed)
        return self.reset_worlds(self._all)

    def reset_worlds(self, worlds: np.ndarray) -> np.ndarray:
        """Start a new episode in each listed world; returns the whole obs array."""
        worlds = np.asarray(worlds, dtype=np.int64).reshape(-1)
        k = len(worlds)
        rows = np.empty((k, self.max_targets, 2), dtype=np.int8)
        uniforms = np.empty((k, self._n_uniforms), dtype=np.float64)
        for i, n in enumerate(worlds):
            rng = self._rngs[n]
            u = rng.random(self._n_uniforms + 1)
            uniforms[i] = u[1:]
            task = self._pinned.get(int(n))
            if task is None:
                if not self.tasks:
                    raise ConfigError("no tasks: pass tasks=... or call set_task() before reset")
                index = min(int(u[0] * len(self.tasks)), len(self.tasks) - 1)
                task = self.tasks[index]
                rows[i] = self._task_table[index]
            else:
                index = -1
                rows[i] = _target_rows(task, self.max_targets)
            self.task_index[n] = index
            self.world_tasks[n] = task
        cfg = self.config
        self._reset_kernel(
            *self._layout,
            self.targets,
            self.remaining,
            self.steps,
            worlds,
            rows,
            uniforms,
            cfg.num_balls,
            cfg.num_boxes,
        )
        self.episode_return[worlds] = 0.0
        self.episode_target_pickups[worlds] = 0
        self.episode_pickups[worlds] = 0
        self._observe_kernel(*self._layout, worlds, self.obs)
        return self.obs

    # ------------------------------------------------------------------ step
    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step every world. Returns obs (N,A,V,V,C) uint8 (the world's own buffer: copy it
        to keep it), rewards (N,A) float32, terminated (N,), truncated (N,) and info with
        ``picked`` (N,A: 0 nothing, 1 target, 2 partial, 3 other), ``done_worlds`` and, when
        some world ended, ``final_obs`` (their last observations) and ``episodes``."""
        acts = np.asarray(actions)
        if acts.shape != self._action_shape or acts.dtype != np.int64:
            acts = check_actions(acts, self.num_worlds, self.config.num_agents)
        bad = K.first_bad_action(acts, NUM_ACTIONS)
        if bad >= 0:
            check_actions(acts, self.num_worlds, self.config.num_agents)  # raises, names it
        ended = self._advance_kernel(
            *self._layout,
            self.targets,
            self.remaining,
            self.steps,
            self.config.max_steps,
            acts,
            self._reward_vec,
            self.rewards,
            self.picked,
            self.episode_return,
            self.episode_pickups,
            self.episode_target_pickups,
            self.terminated,
            self.truncated,
            self.obs,
        )
        info: dict = {"picked": self.picked.copy()}
        terminated = self.terminated.copy()
        truncated = self.truncated.copy()
        if ended:
            done = np.flatnonzero(terminated | truncated)
            info["done_worlds"] = done
            info["final_obs"] = self.obs[done].copy()
            info["episodes"] = [self.episode_summary(int(n), bool(terminated[n])) for n in done]
            if self.auto_reset:
                self.reset_worlds(done)
        else:
            info["done_worlds"] = _NO_WORLDS
        return self.obs, self.rewards.copy(), terminated, truncated, info

    def episode_summary(self, n: int, success: bool) -> dict:
        task = self.world_tasks[n]
        return {
            "world": n,
            "task_index": int(self.task_index[n]),
            "instruction": task.instruction if task else "",
            "success": success,
            "steps": int(self.steps[n]),
            "team_reward": float(self.episode_return[n]),
            "target_pickups": int(self.episode_target_pickups[n]),
            "pickups": int(self.episode_pickups[n]),
        }

    # ------------------------------------------------------------------ views
    def stacked_obs(self, obs: np.ndarray | None = None) -> np.ndarray:
        """The paper's form: (N, V, V, C * A), agent-major on the channel axis (channels
        a*C .. a*C+C-1 are agent a's), so the views are stacked, never interleaved."""
        return stack_views(self.obs if obs is None else obs)


def stack_views(obs: np.ndarray) -> np.ndarray:
    """(..., A, V, V, C) -> (..., V, V, A*C), agent-major on the channel axis."""
    *lead, a, v, _, c = obs.shape
    k = len(lead)
    order = (*range(k), k + 1, k + 2, k, k + 3)  # (..., V, V, A, C)
    return obs.transpose(order).reshape(*lead, v, v, a * c)


def _target_rows(task: Task, max_targets: int) -> np.ndarray:
    """The task's target rows, most specific first: the reset kernel guarantees each target
    an object in row order, and a color-only or any-shape target must not take the one
    object that a color-and-shape target needs."""
    rows = task.as_array(max_targets)
    used = rows[: int((rows[:, 0] != -1).sum())]
    specificity = (used[:, 1] != 0).astype(int) * 2 + (used[:, 0] != 0).astype(int)
    rows[: len(used)] = used[np.argsort(-specificity, kind="stable")]
    return rows
