#!/usr/bin/env python3
"""Random-action throughput of FindShape against the ``multigrid`` package, in one run.

    python scripts/bench_env.py [--json OUT] [--seconds S] [--repeats R] [--check] [--profile]

Contenders, each on the paper's world (20x20 with walls, 3 agents, 7x7 views, 10 balls,
10 boxes, 200 steps an episode), full observations computed every step, resets included:

* ``batched``: ``findshape_sim.BatchedWorld`` at N = 1, 64, 256, 1024 worlds (it
  auto-resets inside ``step``; from N = core.PARALLEL_THRESHOLD up it picks its numba
  prange kernels; the JSON's ``batched_kernels`` says which ran),
  on the tasks of ``load_instructions("paper")``;
* ``single_gym``: one ``gymnasium.make("FindShape20x20-v0")`` env, as users get it
  (gymnasium's default wrappers included), reset by the loop when an episode ends;
* ``multigrid``: ``multigrid`` 0.1.0 from PyPI (Gymnasium, numba observation kernel) on its
  closest equivalent, ``make_multigrid_env`` below, reset when an episode ends.

Actions are drawn in bulk with numpy before any timing, for every contender, from the same
distribution: uniform over our 5 actions (still, left, right, forward, pickup). multigrid
gets them mapped to (done, left, right, forward, pickup) -- its ``done`` is a no-op, like
our ``still`` -- and, since its ``step`` takes a dict per step, those dicts are built ahead
of timing too, holding plain Python ints (the form its ``handle_actions`` compares fastest
against its ``Action`` enum; numpy scalars there cost it about 3x).

Agent-steps = env steps x agents. Each contender is prepared and warmed up first (numba
JIT compiled, an episode end and reset run); then ``--repeats`` rounds of
``--seconds / --repeats`` seconds each, interleaved across contenders so that load from
elsewhere on a shared machine hits them alike; each contender's best round is reported,
all rounds are kept in the JSON, with the load average before and after.

``--profile`` also times the core's parts at each N (kernels serial and parallel, resets,
Python overhead). On a loaded machine numba's OpenMP layer, with libgomp's default
(spinning) wait policy, can make every parallel kernel launch cost a scheduler slice
(~20 ms); compare with ``OMP_WAIT_POLICY=passive`` or ``NUMBA_THREADING_LAYER=workqueue``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from findshape_sim import BatchedWorld, Target, Task, WorldConfig, core
from findshape_sim.constants import NUM_ACTIONS

BATCHED_NS = (1, 64, 256, 1024)
GYM_ID = "FindShape20x20-v0"
# Bars on the 2-core development machine.
BAR_BATCHED_VS_MULTIGRID = 20.0
BAR_SINGLE_VS_MULTIGRID = 1.0

# Our action code -> multigrid.core.actions.Action value:
# still -> done (6), left -> left (0), right -> right (1), forward -> forward (2),
# pickup -> pickup (3).
MULTIGRID_ACTION_OF_OURS = np.array([6, 0, 1, 2, 3], dtype=np.int64)

_FALLBACK_TASKS = (
    ("collect the red boxes", (("red", "box"),)),
    ("collect the blue balls", (("blue", "ball"),)),
    ("collect the green objects", (("green", None),)),
    ("collect the balls", ((None, "ball"),)),
    ("collect the yellow boxes and the red balls", (("yellow", "box"), ("red", "ball"))),
)


def bench_tasks() -> list[Task]:
    """The paper's instructions when ``findshape_sim.instructions`` exists, else a few."""
    try:
        from findshape_sim.instructions import load_instructions

        tasks = list(load_instructions("paper").tasks)
        if tasks:
            return tasks
    except Exception:  # not written yet, or no such split: the fallback is as good here
        pass
    return [
        Task(tuple(Target.from_names(c, s) for c, s in targets), text)
        for text, targets in _FALLBACK_TASKS
    ]


def draw_actions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Uniform over our NUM_ACTIONS actions, int64 (BatchedWorld's fast path dtype)."""
    return rng.integers(0, NUM_ACTIONS, size=shape, dtype=np.int64)


@dataclass
class Contender:
    """A prepared, warmed-up contender: ``run_chunk()`` does some env steps and returns
    how many; each env step is ``agents_per_step`` agent-steps."""

    name: str
    run_chunk: Callable[[], int]
    agents_per_step: int
    close: Callable[[], None] = lambda: None
    rates: list[float] = field(default_factory=list)
    notes: dict = field(default_factory=dict)

    def time_once(self, seconds: float) -> float:
        """Run chunks until ``seconds`` pass; record and return agent-steps/s."""
        run_chunk = self.run_chunk
        steps = 0
        start = time.perf_counter()
        while True:
            steps += run_chunk()
            elapsed = time.perf_counter() - start
            if elapsed >= seconds:
                break
        rate = steps * self.agents_per_step / elapsed
        self.rates.append(rate)
        return rate

    @property
    def best(self) -> float:
        return max(self.rates) if self.rates else float("nan")

    def result(self) -> dict:
        return {
            "best": self.best,
            "repeats": list(self.rates),
            "agents_per_step": self.agents_per_step,
        }


def _measure(contender: Contender, seconds: float, repeats: int) -> dict:
    try:
        for _ in range(repeats):
            contender.time_once(seconds / repeats)
    finally:
        contender.close()
    return contender.result()


# ------------------------------------------------------------------------------ batched
def prepare_batched(
    num_worlds: int, tasks: Sequence[Task] | None = None, seed: int = 0, warmup_steps: int = 20
) -> Contender:
    """``BatchedWorld(num_worlds)`` on the paper's world, auto-resetting, warmed up."""
    cfg = WorldConfig()
    world = BatchedWorld(num_worlds, cfg, tasks=tasks or bench_tasks(), seed=seed)
    world.reset()
    rng = np.random.default_rng(seed)
    # Enough pre-drawn steps that a chunk takes a few ms to tens of ms, cycled.
    chunk = int(np.clip(4096 // num_worlds, 16, 1024))
    actions = draw_actions(rng, (chunk, num_worlds, cfg.num_agents))
    for i in range(warmup_steps):
        world.step(actions[i % chunk])

    def run_chunk() -> int:
        step = world.step
        for i in range(chunk):
            step(actions[i])
        return chunk

    from findshape_sim import _kernels as kern

    parallel = world._advance_kernel is kern.advance_parallel
    return Contender(
        f"batched N={num_worlds}",
        run_chunk,
        num_worlds * cfg.num_agents,
        notes={"kernels": "parallel" if parallel else "serial"},
    )


def measure_batched(
    num_worlds: int,
    seconds: float,
    repeats: int = 1,
    tasks: Sequence[Task] | None = None,
    seed: int = 0,
) -> dict:
    """Agent-steps/s of ``BatchedWorld(num_worlds)`` under uniform random actions."""
    return _measure(prepare_batched(num_worlds, tasks, seed), seconds, repeats)


# ------------------------------------------------------------------------------ gymnasium
def _gym_actions(action_space, rng: np.random.Generator, count: int) -> tuple[list, int]:
    """``count`` pre-built actions for ``action_space`` (uniform over our 5 actions per
    agent) and the number of agents they drive."""
    from gymnasium import spaces

    if isinstance(action_space, spaces.MultiDiscrete):
        agents = int(np.prod(action_space.nvec.shape))
        raw = draw_actions(rng, (count, *action_space.nvec.shape))
        return [row.astype(action_space.dtype) for row in raw], agents
    if isinstance(action_space, spaces.Discrete):
        raw = draw_actions(rng, (count,))
        return [int(a) for a in raw], 1
    if isinstance(action_space, (spaces.Tuple, spaces.Dict)):
        if isinstance(action_space, spaces.Tuple):
            keys = list(range(len(action_space)))
        else:
            keys = list(action_space.spaces)
        raw = draw_actions(rng, (count, len(keys)))
        if isinstance(action_space, spaces.Tuple):
            return [tuple(int(a) for a in row) for row in raw], len(keys)
        return [dict(zip(keys, map(int, row), strict=True)) for row in raw], len(keys)
    raise TypeError(f"cannot drive action space {action_space}")


def gym_available() -> str | None:
    """None when ``FindShape20x20-v0`` can be made, else why not."""
    try:
        import gymnasium

        import findshape_sim  # noqa: F401  (registers the env)

        gymnasium.spec(GYM_ID)
    except Exception as exc:
        return f"{type(exc).__name__}: {exc}"
    return None


def prepare_single_gym(seed: int = 0) -> Contender:
    """One ``gymnasium.make(FindShape20x20-v0)`` env (default wrappers), warmed up."""
    import gymnasium

    import findshape_sim  # noqa: F401

    env = gymnasium.make(GYM_ID)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    chunk = 1024
    actions, agents = _gym_actions(env.action_space, rng, chunk)
    for a in actions[:300]:  # one episode end and reset at least
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()

    def run_chunk() -> int:
        step, reset = env.step, env.reset
        for a in actions:
            _, _, term, trunc, _ = step(a)
            if term or trunc:
                reset()
        return chunk

    return Contender("single gym env", run_chunk, agents, env.close)


def measure_single_gym(seconds: float, repeats: int = 1, seed: int = 0) -> dict:
    """Agent-steps/s of one ``gymnasium.make(FindShape20x20-v0)`` env, random actions."""
    return _measure(prepare_single_gym(seed), seconds, repeats)


# ------------------------------------------------------------------------------ multigrid
def multigrid_available() -> str | None:
    try:
        import multigrid  # noqa: F401
    except Exception as exc:
        return f"{type(exc).__name__}: {exc}"
    return None


def make_multigrid_env(seed: int = 0):
    """multigrid's closest equivalent of our world: a 20x20 room (walls on the border),
    3 agents placed at random with random headings, 7x7 views with occlusion by walls
    (``see_through_walls=False``, as ours), no two agents on one cell
    (``allow_agent_overlap=False``, as ours), 10 balls + 10 boxes of random colors
    (red/blue/green/yellow, as ours) on random free cells, 200 steps an episode.
    Differences it keeps from ours: an agent carries what it picks up (one object at a
    time; ours removes it from the world) and episodes end only by truncation."""
    from multigrid import MultiGridEnv
    from multigrid.core import Grid
    from multigrid.core.constants import Color
    from multigrid.core.world_object import Ball, Box

    colors = (Color.red, Color.blue, Color.green, Color.yellow)

    class FindShapeLikeMultiGrid(MultiGridEnv):
        def __init__(self):
            super().__init__(
                mission_space="collect the objects",
                agents=3,
                grid_size=20,
                max_steps=200,
                agent_view_size=7,
                see_through_walls=False,
                allow_agent_overlap=False,
            )

        def _gen_grid(self, width, height):
            self.grid = Grid(width, height)
            self.grid.wall_rect(0, 0, width, height)
            for agent in self.agents:
                self.place_agent(agent)
            for _ in range(10):
                self.place_obj(Ball(colors[self._rand_int(0, 4)]))
            for _ in range(10):
                self.place_obj(Box(colors[self._rand_int(0, 4)]))

    env = FindShapeLikeMultiGrid()
    env.reset(seed=seed)
    return env


def prepare_multigrid(seed: int = 0) -> Contender:
    """multigrid's FindShape-like env under the same random actions, JIT warmed up."""
    env = make_multigrid_env(seed)
    agents = env.num_agents
    rng = np.random.default_rng(seed)
    chunk = 1024
    raw = MULTIGRID_ACTION_OF_OURS[draw_actions(rng, (chunk, agents))]
    actions = [dict(enumerate(row)) for row in raw.tolist()]  # plain ints, built ahead
    for a in actions[:300]:  # JIT warm-up (its numba kernels), one reset at least
        _, _, term, trunc, _ = env.step(a)
        if term[0] or trunc[0]:
            env.reset()

    def run_chunk() -> int:
        step, reset = env.step, env.reset
        for a in actions:
            _, _, term, trunc, _ = step(a)
            # Truncation is shared by all agents; termination ('any' mode) too.
            if term[0] or trunc[0]:
                reset()
        return chunk

    return Contender("multigrid", run_chunk, agents, env.close)


def measure_multigrid(seconds: float, repeats: int = 1, seed: int = 0) -> dict:
    """Agent-steps/s of multigrid's FindShape-like env under the same random actions."""
    return _measure(prepare_multigrid(seed), seconds, repeats)


# ------------------------------------------------------------------------------ profile
def _per_call_us(fn: Callable[[], object], seconds: float) -> float:
    """Best-of-3 mean microseconds per call of ``fn``, about ``seconds`` in all."""
    fn()
    t = time.perf_counter()
    fn()
    once = max(time.perf_counter() - t, 1e-7)
    calls = max(1, int(seconds / 3 / once))
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t) / calls)
    return best * 1e6


def _profile_world(n: int, tasks: Sequence[Task], seconds: float) -> dict:
    from findshape_sim import _kernels as kern

    w = BatchedWorld(n, WorldConfig(), tasks=tasks, seed=0)
    w.reset()
    acts = draw_actions(np.random.default_rng(0), (64, n, w.config.num_agents))
    a0 = acts[0]

    def adv(kernel):
        return kernel(
            w.grid, w.color, w.occupant, w.pos, w.heading, w.targets, w.remaining,
            w.steps, 1 << 30, a0, w._reward_vec, w.rewards, w.picked, w.episode_return,
            w.episode_pickups, w.episode_target_pickups, w.terminated, w.truncated, w.obs,
        )  # fmt: skip

    def obs(kernel):
        return kernel(w.grid, w.color, w.occupant, w.pos, w.heading, w._all, w.obs)

    row = {
        "advance_serial": _per_call_us(lambda: adv(kern.advance_serial), seconds),
        "advance_parallel": _per_call_us(lambda: adv(kern.advance_parallel), seconds),
        "observe_serial": _per_call_us(lambda: obs(kern.observe_serial), seconds),
        "observe_parallel": _per_call_us(lambda: obs(kern.observe_parallel), seconds),
        "first_bad_action": _per_call_us(lambda: kern.first_bad_action(a0, NUM_ACTIONS), seconds),
        "reset_all_worlds": _per_call_us(lambda: w.reset_worlds(w._all), seconds),
        "episode_summaries_all_worlds": _per_call_us(
            lambda: [w.episode_summary(i, False) for i in range(n)], seconds
        ),
    }
    w.reset()
    current = (w._advance_kernel, w._observe_kernel, w._reset_kernel)
    variants = {
        "serial": (kern.advance_serial, kern.observe_serial, kern.reset_serial),
        "parallel": (kern.advance_parallel, kern.observe_parallel, kern.reset_parallel),
    }
    counter = iter(range(1 << 62))
    for name, kernels in variants.items():
        # Diagnosis only: swap the kernels this instance picked by PARALLEL_THRESHOLD.
        w._advance_kernel, w._observe_kernel, w._reset_kernel = kernels
        row[f"world_step_{name}"] = _per_call_us(
            lambda: w.step(acts[next(counter) % 64]), seconds * 2
        )
    w._advance_kernel, w._observe_kernel, w._reset_kernel = current
    used = "parallel" if current[0] is kern.advance_parallel else "serial"
    row["python_overhead_per_step"] = row[f"world_step_{used}"] - row[f"advance_{used}"]
    row["kernels_used"] = used
    return row


def profile_core(ns: Sequence[int] = BATCHED_NS, seconds: float = 0.3) -> dict:
    """Per-part timings (microseconds per call) of ``BatchedWorld`` at each N: the advance
    kernel (act + observe, no episode end), serial and parallel; the observe kernel alone;
    a reset of every world (Python loop over the per-world generators + reset and observe
    kernels); the per-ended-world bookkeeping; ``world.step`` with the serial and with the
    parallel kernels (auto-resets included); and the Python wrapper's overhead per step."""
    tasks = bench_tasks()
    return {str(n): _profile_world(n, tasks, seconds) for n in ns}


def print_profile(profile: dict) -> None:
    keys = [k for k in next(iter(profile.values())) if k != "kernels_used"]
    print("core profile, microseconds per call (best of 3):")
    print(f"{'':30s}" + "".join(f"{'N=' + n:>12s}" for n in profile))
    for k in keys:
        print(f"{k:30s}" + "".join(f"{profile[n][k]:12.1f}" for n in profile))
    print(f"{'kernels_used':30s}" + "".join(f"{profile[n]['kernels_used']:>12s}" for n in profile))


# ------------------------------------------------------------------------------ the run
def machine_notes() -> dict:
    import numba

    notes = {
        "cores": os.cpu_count(),
        "load_average": list(os.getloadavg()),
        "numba_threads": numba.get_num_threads(),
        "numba_threading_layer_config": numba.config.THREADING_LAYER,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "platform": platform.platform(),
        # What changes how the parallel kernels behave on a shared machine.
        "env": {
            k: os.environ.get(k)
            for k in ("NUMBA_NUM_THREADS", "NUMBA_THREADING_LAYER", "OMP_WAIT_POLICY")
        },
    }
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    notes["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return notes


def _threading_layer() -> str | None:
    """The layer numba's parallel kernels ran on (None before any parallel launch)."""
    import numba

    try:
        return numba.threading_layer()
    except ValueError:
        return None


def _ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or not b > 0:
        return None
    return a / b


def run_bench(
    seconds: float = 3.0,
    repeats: int = 5,
    ns: Sequence[int] = BATCHED_NS,
    gym: bool = True,
    multigrid: bool = True,
    log: Callable[[str], None] | None = None,
) -> dict:
    """Measure every contender; returns the JSON-able result (see the module docstring).

    ``seconds`` is each contender's total timed time, split over ``repeats`` rounds. The
    rounds are interleaved (round 1 of every contender, then round 2, ...), so that a burst
    of load from elsewhere on a shared machine hits every contender alike, and each
    contender's best round is kept."""
    log = log or (lambda _msg: None)
    notes = machine_notes()
    load_before = notes.pop("load_average")
    tasks = bench_tasks()

    contenders: dict[str, Contender] = {}
    for n in ns:
        contenders[f"batched:{n}"] = prepare_batched(n, tasks)
    why_no_gym = gym_available() if gym else "not requested"
    if why_no_gym is None:
        contenders["single_gym"] = prepare_single_gym()
    else:
        log(f"single gym env  skipped ({why_no_gym})")
    why_no_mg = multigrid_available() if multigrid else "not requested"
    if why_no_mg is None:
        contenders["multigrid"] = prepare_multigrid()
    else:
        log(f"multigrid       skipped ({why_no_mg})")

    try:
        for _ in range(repeats):
            for c in contenders.values():
                c.time_once(seconds / repeats)
    finally:
        for c in contenders.values():
            c.close()
    for c in contenders.values():
        spread = f"(repeats {min(c.rates):,.0f} .. {max(c.rates):,.0f})"
        kernels = f", {c.notes['kernels']} kernels" if "kernels" in c.notes else ""
        log(f"{c.name:<15s} {c.best:>14,.0f} agent-steps/s  {spread}{kernels}")

    batched = {str(n): contenders[f"batched:{n}"].best for n in ns}
    batched_repeats = {str(n): contenders[f"batched:{n}"].rates for n in ns}
    best_n = max(batched, key=batched.get) if batched else None
    best = batched[best_n] if best_n is not None else None
    single_c = contenders.get("single_gym")
    mg_c = contenders.get("multigrid")
    single = single_c.best if single_c else None
    mg = mg_c.best if mg_c else None
    notes["load_average_before"] = load_before
    notes["load_average_after"] = list(os.getloadavg())
    notes["numba_threading_layer"] = _threading_layer()
    notes["core_parallel_threshold"] = getattr(core, "PARALLEL_THRESHOLD", None)
    result: dict = {
        "seconds_per_contender": seconds,
        "repeats": repeats,
        "batched_agent_steps_per_s": batched,
        "batched_repeats": batched_repeats,
        "batched_kernels": {str(n): contenders[f"batched:{n}"].notes["kernels"] for n in ns},
        "batched_best_n": int(best_n) if best_n is not None else None,
        "batched_best_agent_steps_per_s": best,
        "single_gym_agent_steps_per_s": single,
        "single_gym_repeats": single_c.rates if single_c else None,
        "single_gym_skipped": why_no_gym,
        "multigrid_agent_steps_per_s": mg,
        "multigrid_repeats": mg_c.rates if mg_c else None,
        "multigrid_skipped": why_no_mg,
        "ratio_batched_vs_multigrid": _ratio(best, mg),
        "ratio_single_vs_multigrid": _ratio(single, mg),
        "bars": {
            "batched_vs_multigrid": BAR_BATCHED_VS_MULTIGRID,
            "single_vs_multigrid": BAR_SINGLE_VS_MULTIGRID,
        },
        "machine": notes,
        "actions": "uniform over still/left/right/forward/pickup, drawn ahead with numpy; "
        "multigrid gets done/left/right/forward/pickup as plain-int dicts built ahead",
    }
    rb, rs = result["ratio_batched_vs_multigrid"], result["ratio_single_vs_multigrid"]
    result["bars_met"] = {
        "batched_vs_multigrid": None if rb is None else rb >= BAR_BATCHED_VS_MULTIGRID,
        "single_vs_multigrid": None if rs is None else rs >= BAR_SINGLE_VS_MULTIGRID,
    }
    return result


def _fmt_ratio(r: float | None, bar: float) -> str:
    if r is None:
        return "n/a"
    return f"{r:.1f}x (bar {bar:g}x: {'met' if r >= bar else 'NOT met'})"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", metavar="OUT", help="write the results here as JSON")
    parser.add_argument(
        "--seconds", type=float, default=3.0, help="timed seconds per contender (default 3)"
    )
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats (best is kept)")
    parser.add_argument(
        "--ns", type=int, nargs="+", default=list(BATCHED_NS), help="batched world counts"
    )
    parser.add_argument("--no-gym", action="store_true", help="skip the gymnasium env")
    parser.add_argument("--no-multigrid", action="store_true", help="skip multigrid")
    parser.add_argument("--check", action="store_true", help="exit 1 when a bar is not met")
    parser.add_argument(
        "--profile", action="store_true", help="also time the core's parts at each N"
    )
    args = parser.parse_args(argv)
    if args.seconds <= 0 or args.repeats < 1:
        parser.error("--seconds must be > 0 and --repeats >= 1")

    import numba

    print(
        f"cores={os.cpu_count()} numba_threads={numba.get_num_threads()} "
        f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}",
        flush=True,
    )
    result = run_bench(
        args.seconds,
        args.repeats,
        args.ns,
        gym=not args.no_gym,
        multigrid=not args.no_multigrid,
        log=lambda msg: print(msg, flush=True),
    )
    if args.profile:
        result["profile_us"] = profile_core(args.ns)
        print_profile(result["profile_us"])
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    best_n = result["batched_best_n"]
    print(
        f"batched best (N={best_n}) vs multigrid: "
        f"{_fmt_ratio(result['ratio_batched_vs_multigrid'], BAR_BATCHED_VS_MULTIGRID)}"
    )
    print(
        "single gym env vs multigrid: "
        f"{_fmt_ratio(result['ratio_single_vs_multigrid'], BAR_SINGLE_VS_MULTIGRID)}"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)
            f.write("\n")
        print(f"wrote {args.json}")
    if args.check and any(v is False for v in result["bars_met"].values()):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
