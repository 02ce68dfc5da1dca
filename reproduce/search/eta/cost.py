"""What a wolf costs, before it runs: a model of its wall time from its config, and the
schedule of a whole search across workers with GWO's iteration barrier.

This module's one job is prediction; it trains nothing. One wolf's wall time is

    setup_s + env_steps * (overhead_s + flops_per_step / flop_rate)

* ``env_steps``: the steps it will train, ``episodes x time_steps`` times the fraction of
  that the measured wolves actually ran (MountainCar episodes end at the goal);
* ``flops_per_step``: the arithmetic of one env step (:func:`flops_per_step`): the actor on
  one observation, and one DDPG gradient step on a minibatch of ``batch_size``;
* ``setup_s`` (building the networks, tracing and compiling), ``overhead_s`` (per step work
  that does not grow with the networks: the env, the memory, Adam and the soft update's
  many small kernels) and ``flop_rate`` are measured: :meth:`CostModel.fit` fits them to
  finished evaluations by least squares.

A search is then scheduled as the driver runs it (:func:`schedule`): each iteration's
wolves go to the workers costliest first (longest-processing-time order), a worker takes
the next wolf as soon as it is free, and the next iteration starts only when the last
wolf of this one has finished (GWO needs every fitness before it moves the pack).
While a search runs, the iterations GWO has not asked for yet are costed from the measured
wall times of its last completed iterations (:data:`RECENT_PACKS`), since the pack they
come from sits near the leaders, far from a uniform draw of the space; before any
iteration has completed, from packs drawn from the space (:func:`sample_space`).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from reproduce.search.searchdir import parse_value


def _dense_flops(sizes: Sequence[int]) -> int:
    """Multiply-adds x 2 of one sample through Dense layers of these widths."""
    return 2 * sum(int(a) * int(b) for a, b in zip(sizes[:-1], sizes[1:]))


def update_flops(obs_dim: int, act_dim: int, critic_layers: Sequence[int],
                 actor_layers: Sequence[int], batch_size: int) -> int:
    """Floating-point operations of one DDPG gradient step (matmuls only; elementwise work,
    Adam and the soft update not counted).

    With A and C the forward FLOPs of one sample through the actor and the critic, and B
    the batch: the target actor and target critic forward (A + C), the critic's forward and
    backward (C + 2C: gradients of the weights and of the inputs), the actor loss's actor
    and critic forward (A + C), its backward through the critic to the action (C) and
    through the actor (2A): B (4A + 6C).
    """
    actor = _dense_flops([obs_dim, *actor_layers, act_dim])
    critic = _dense_flops([obs_dim + act_dim, *critic_layers, 1])
    return int(batch_size) * (4 * actor + 6 * critic)


def flops_per_step(obs_dim: int, act_dim: int, critic_layers: Sequence[int],
                   actor_layers: Sequence[int], batch_size: int) -> float:
    """Floating-point operations of one env step of DDPG training (matmuls only): one
    gradient step (:func:`update_flops`) plus the actor on the step's observation (A)."""
    return float(update_flops(obs_dim, act_dim, critic_layers, actor_layers, batch_size)
                 + _dense_flops([obs_dim, *actor_layers, act_dim]))


def wolf_work(cfg: Mapping, obs_dim: int, act_dim: int) -> tuple[int, float]:
    """(planned env steps, FLOPs per env step) of a validated run config."""
    steps = int(cfg["episodes"]) * int(cfg["time_steps"])
    return steps, flops_per_step(obs_dim, act_dim, cfg["critic_layers"], cfg["actor_layers"],
                                 cfg["batch_size"])


@dataclass(frozen=True)
class Sample:
    """One finished evaluation, as the model sees it."""

    planned_steps: int
    env_steps: int
    flops_per_step: float
    wall_s: float
    setup_s: float | None = None  # None where it was not measured (rows read back)


@dataclass(frozen=True)
class CostModel:
    """Seconds of one wolf = setup_s + steps_ratio * planned steps * (overhead_s + flops / flop_rate)."""

    setup_s: float
    overhead_s: float
    flop_rate: float  # FLOP/s while training
    steps_ratio: float = 1.0
    source: str = "documented defaults"
    samples: int = 0

    def step_s(self, flops: float) -> float:
        return self.overhead_s + flops / self.flop_rate

    def predict(self, planned_steps: float, flops: float) -> float:
        return self.setup_s + self.steps_ratio * planned_steps * self.step_s(flops)

    def steps_per_s(self, flops: float) -> float:
        return 1.0 / self.step_s(flops)

    @classmethod
    def fit(cls, samples: Iterable[Sample], default: CostModel) -> CostModel:
        """Fit to finished evaluations; `default` fills what they cannot determine (the
        set-up where none was measured; the whole model without samples)."""
        rows = [s for s in samples if s.env_steps > 0 and math.isfinite(s.wall_s) and s.wall_s > 0]
        if not rows:
            return default
        setups = [s.setup_s for s in rows if s.setup_s is not None and math.isfinite(s.setup_s)]
        setup = float(np.mean(setups)) if setups else default.setup_s
        per_step, flops = [], []
        for s in rows:
            own = s.setup_s if s.setup_s is not None and math.isfinite(s.setup_s) else setup
            per_step.append(max(s.wall_s - min(own, s.wall_s), 1e-9) / s.env_steps)
            flops.append(s.flops_per_step)
        per_step, flops = np.array(per_step), np.array(flops)
        overhead, inv_rate = _nonneg_line(flops, per_step)
        if inv_rate <= 0:  # one size, or noise: all of it at the mean FLOP count
            inv_rate = float(np.mean(per_step) / max(np.mean(flops), 1.0))
            overhead = 0.0
        ratio = sum(s.env_steps for s in rows) / max(sum(s.planned_steps for s in rows), 1)
        return cls(setup, overhead, 1.0 / inv_rate, min(ratio, 1.0),
                   f"fitted to {len(rows)} finished evaluation(s)", len(rows))

    def describe(self, flops: float | None = None) -> str:
        text = (f"{self.setup_s:.1f} s set-up per wolf, {self.overhead_s * 1e6:.0f} us + FLOPs / "
                f"{self.flop_rate / 1e9:.1f} GFLOP/s per env step")
        if flops is not None:
            text += f" ({self.steps_per_s(flops):,.0f} env steps/s at {flops / 1e6:.1f} MFLOP/step)"
        return f"{text}; {self.source}"


def _nonneg_line(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares y = a + b x with a, b >= 0."""
    if len(x) >= 2 and np.ptp(x) > 0:
        b, a = np.polyfit(x, y, 1)
        if a >= 0 and b >= 0:
            return float(a), float(b)
    b = float(np.dot(x, y) / max(np.dot(x, x), 1e-30))  # through the origin
    return 0.0, max(b, 0.0)


def lpt_order(costs: Sequence[float]) -> list[int]:
    """Indices of `costs`, costliest first (ties: lower index first)."""
    return sorted(range(len(costs)), key=lambda i: (-costs[i], i))


def makespan(costs: Sequence[float], workers: int) -> float:
    """Wall time of one iteration: wolves handed out costliest first, each to the worker
    that frees up first."""
    free = [0.0] * max(1, min(int(workers), len(costs) or 1))
    heapq.heapify(free)
    for i in lpt_order(costs):
        heapq.heappush(free, heapq.heappop(free) + costs[i])
    return max(free)


@dataclass(frozen=True)
class Schedule:
    wall_s: float
    busy_s: float
    workers: int

    @property
    def utilisation(self) -> float:
        return self.busy_s / (self.workers * self.wall_s) if self.wall_s > 0 else 1.0


def schedule(iterations: Iterable[Sequence[float]], workers: int, worker_start_s: float = 0.0,
             starts: int = 0) -> Schedule:
    """Simulated wall time of iterations of predicted wolf costs on `workers` workers,
    with the barrier between iterations, plus `starts` worker (re)starts of
    `worker_start_s` each, shared out over the workers."""
    wall = busy = 0.0
    for costs in iterations:
        wall += makespan(costs, workers)
        busy += float(sum(costs))
    wall += starts * worker_start_s / max(1, workers)
    return Schedule(wall, busy, max(1, workers))


# ------------------------------------------------------------------ a search's ETA

#: The documented cost of a wolf per engine on the development machine (one worker = one
#: core; docs/SEARCH.md, "The cost model"), used until evaluations have been measured.
DEFAULT_MODELS = {
    "graph": CostModel(setup_s=5.0, overhead_s=30e-6, flop_rate=60e9,
                       source="documented graph-engine rates (docs/SEARCH.md)"),
    "gym": CostModel(setup_s=1.0, overhead_s=1.6e-3, flop_rate=20e9,
                     source="documented gym-engine rates (docs/SEARCH.md)"),
}
WORKER_START_S = 5.0  # a new worker process loading TensorFlow
FUTURE_PACKS = 5      # packs drawn from the space to stand for the iterations not yet asked
FUTURE_SEED = 0x6574612D  # fixed: the same search gets the same ETA sample
RECENT_PACKS = 10     # completed iterations whose measured wall times stand for the ones not yet asked


def stratified_unit(n: int, dims: int, seed: int) -> np.ndarray:
    """n points in [0, 1)^dims, one in each of n equal strata along every dimension
    (Latin hypercube), from a fixed seed: the same n always gives the same points."""
    rng = np.random.default_rng(seed)
    strata = np.stack([rng.permutation(n) for _ in range(dims)], axis=1)
    return (strata + rng.random((n, dims))) / n


def sample_space(space, n: int, seed: int) -> list[dict]:
    """n decoded wolves of `space` at the points of :func:`stratified_unit` (n, seed)."""
    lo, hi = np.asarray(space.lower), np.asarray(space.upper)
    return space.decode_population(lo + stratified_unit(n, space.dims, seed) * (hi - lo))


class SearchEta:
    """The ETA of a search while it runs: the cost model fitted to its finished wolves,
    the unfinished wolves of the current iteration scheduled costliest first, and the
    iterations not yet asked at the measured cost of the last completed ones (GWO has not
    placed them yet), or as packs drawn from the space while none has completed."""

    def __init__(self, space, base: Mapping, caps: tuple, obs_dim: int, act_dim: int,
                 engine: str, workers: int, wolves: int, max_tasks: int | None,
                 trainings: int = 1) -> None:
        self.space, self.base, self.caps = space, base, caps
        self.trainings = max(1, int(trainings))  # --fitness-seeds: a wolf's trainings
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.default = DEFAULT_MODELS[engine]
        self.workers, self.wolves, self.max_tasks = max(1, workers), wolves, max_tasks
        self.samples: list[Sample] = []
        self.walls: dict[int, list[float]] = {}  # iteration -> wall s of each of its recorded wolves
        self.steps: dict[int, int] = {}  # iteration -> env steps its finished wolves trained
        self._model: CostModel | None = None
        self.future = [self.work(hp) for hp in sample_space(space, wolves * FUTURE_PACKS, FUTURE_SEED)]

    def work(self, hparams: Mapping) -> tuple[int, float]:
        """(planned env steps, FLOPs per step) of a wolf, all its trainings together; (0, 0)
        for an invalid config."""
        from reproduce.config import ConfigError
        from reproduce.search.wolf import wolf_config

        try:
            cfg = wolf_config(hparams, self.base, *self.caps)
        except ConfigError:
            return 0, 0.0
        steps, flops = wolf_work(cfg, self.obs_dim, self.act_dim)
        return steps * self.trainings, flops

    def add(self, work: tuple[int, float], env_steps: int, wall_s: float,
            setup_s: float | None = None, iteration: int | None = None) -> None:
        """A finished evaluation; with its `iteration`, also a wolf of that iteration's pack."""
        self.samples.append(Sample(work[0], int(env_steps), work[1], float(wall_s), setup_s))
        self._model = None
        if iteration is not None:
            self.steps[int(iteration)] = self.steps.get(int(iteration), 0) + int(env_steps)
            self.record(iteration, wall_s)

    def record(self, iteration: int, wall_s: float) -> None:
        """One wolf of `iteration` is done after `wall_s` (0 for a config that never ran; a
        crash without a time counts as 0). An iteration is complete once it has `wolves`."""
        wall_s = float(wall_s)
        self.walls.setdefault(int(iteration), []).append(wall_s if math.isfinite(wall_s) else 0.0)

    def add_row(self, row: Mapping) -> None:
        """A finished row of wolves.csv (hyperparameters as written); its set-up is unknown."""
        hp = {n: parse_value(row[n]) for n in self.space.names}
        steps, flops = self.work(hp)
        planned = int(row["episodes_used"]) * int(row["time_steps_used"]) * self.trainings or steps
        self.add((planned, flops), row["env_steps"], row["wall_s"], iteration=row["iteration"])

    @property
    def model(self) -> CostModel:
        if self._model is None:
            self._model = CostModel.fit(self.samples, self.default)
        return self._model

    def cost(self, work: tuple[int, float]) -> float:
        return self.model.predict(*work) if work[0] else 0.0

    def future_schedule(self) -> Schedule:
        """The FUTURE_PACKS packs drawn from the space, scheduled one iteration after another."""
        costs = [self.cost(w) for w in self.future]
        return schedule([costs[i:i + self.wolves] for i in range(0, len(costs), self.wolves)],
                        self.workers)

    def recent_packs(self) -> list[list[float]]:
        """Measured wall times of the wolves of the last RECENT_PACKS completed iterations."""
        done = sorted(t for t, walls in self.walls.items() if len(walls) >= self.wolves)
        return [self.walls[t] for t in done[-RECENT_PACKS:]]

    def iteration_s(self) -> float:
        """Mean wall time of one iteration not yet asked: the last completed iterations'
        measured wolves rescheduled on this ETA's workers, or, while none has completed,
        the packs drawn from the space."""
        recent = self.recent_packs()
        if recent:
            return schedule(recent, self.workers).wall_s / len(recent)
        return self.future_schedule().wall_s / FUTURE_PACKS

    def describe(self) -> str:
        """Where the ETA comes from, for its line."""
        recent = self.recent_packs()
        future = (f"the iterations not yet asked at the measured cost of the last {len(recent)} "
                  "completed iteration(s)" if recent else
                  f"the iterations not yet asked as {FUTURE_PACKS} packs drawn from the space")
        return f"{self.model.describe()}; {future}"

    def env_steps_per_iteration(self) -> float:
        """Expected env steps of one iteration of wolves drawn from the space: the mean
        planned steps of the FUTURE_PACKS packs, times the fraction of planned steps the
        measured wolves trained (MountainCar's episodes end at the goal), times the pack."""
        planned = float(np.mean([w[0] for w in self.future])) if self.future else 0.0
        return self.model.steps_ratio * planned * self.wolves

    def iterations_to_budget(self, limit: int) -> int | None:
        """The fewest iterations of wolves drawn from the space whose expected env steps
        reach `limit` (what `--budget-env-steps` stops at); None if an iteration is
        expected to train no steps."""
        per = self.env_steps_per_iteration()
        return max(1, math.ceil(limit / per)) if per > 0 else None

    def budget_iterations(self, limit: int, iteration: int, pending: Sequence[tuple[int, float]],
                          iterations_left: int) -> tuple[int, float]:
        """(iterations expected to start after the current one under --budget-env-steps
        `limit`, env steps per iteration they are expected at): the current iteration
        counts its finished wolves' steps and its `pending` wolves' planned steps at the
        measured fraction; the later ones cost the mean of the last RECENT_PACKS complete
        iterations (or of packs drawn from the space before any); at most `iterations_left`."""
        complete = [self.steps.get(t, 0) for t in range(iteration)][-RECENT_PACKS:]
        per = sum(complete) / len(complete) if complete else self.env_steps_per_iteration()
        spent = (sum(s for t, s in self.steps.items() if t <= iteration)
                 + self.model.steps_ratio * sum(w[0] for w in pending))
        return budget_iterations_left(limit, spent, per, iterations_left), per

    def remaining(self, pending: Sequence[tuple[int, float]], iterations_left: int,
                  fresh: bool = False) -> float:
        """Wall seconds for the current iteration's `pending` wolves, then
        `iterations_left` whole iterations; `fresh`: the workers have still to start."""
        evals = len(pending) + iterations_left * self.wolves
        if not evals:
            return 0.0
        starts = (self.workers if fresh else 0) + (evals // self.max_tasks if self.max_tasks else 0)
        wall = makespan([self.cost(w) for w in pending], self.workers) if pending else 0.0
        return wall + iterations_left * self.iteration_s() + starts * WORKER_START_S / self.workers


def budget_iterations_left(limit: int, spent_after_current: float, per_iteration: float,
                           iterations_left: int) -> int:
    """How many iterations after the current one are expected to start under
    --budget-env-steps `limit` (each starts while the iterations before it spent less),
    at `per_iteration` env steps each, bounded by the `iterations_left` of --iterations."""
    if spent_after_current >= limit:
        return 0
    if per_iteration <= 0:
        return iterations_left
    return min(iterations_left, math.ceil((limit - spent_after_current) / per_iteration))


def fmt_duration(seconds: float) -> str:
    """Seconds as "[Dd ]H:MM:SS" (ETAs and wall times); "?" if not finite."""
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    days, rest = divmod(seconds, 86400)
    h, rest = divmod(rest, 3600)
    m, s = divmod(rest, 60)
    return (f"{days}d " if days else "") + f"{h}:{m:02d}:{s:02d}"
