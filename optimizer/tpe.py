"""Optuna's TPE sampler with median pruning, asked and told one batch of wolves at a time.

This module's one job is the TPE side of a search (``reproduce search --method tpe``): an
Optuna study whose trials are points of the unit cube ``[0, 1]^dims`` (one float per
dimension, named ``x00``, ``x01``, ...), which the caller decodes with
``optimizer.space.SearchSpace`` exactly as it decodes GWO's and random search's wolves.

* **Sampler and pruner** as rl-baselines3-zoo's ``--optimize`` builds them by default:
  ``TPESampler(n_startup_trials=10, multivariate=True, seed=<search seed>)`` and
  ``MedianPruner(n_startup_trials=10, n_warmup_steps=REPORTS // 3)``.
* **Batches.** :meth:`TPESearch.ask` creates ``wolves`` trials at once, one after the other
  (Optuna 5's TPE is a constant liar by default: each sees the batch's earlier trials as
  running); the caller trains them in parallel, reports their intermediate values
  (:meth:`TPESearch.report`) as each finishes, and :meth:`TPESearch.tell` tells the whole
  batch in trial order. So the study does not depend on the order wolves finish in.
* **Pruning against earlier batches only.** A wolf reports its fitness so far at steps
  1..REPORTS. It is judged, in its worker, against :meth:`TPESearch.thresholds`: for each
  step, what ``MedianPruner.prune`` computes from the study's COMPLETE trials, all of
  earlier batches while a batch runs (its own trials are told at its end). :func:`pruned_at`
  applies MedianPruner's rule to a wolf's reports.
* **Storage and resuming.** The study lives in a JournalStorage file, appended and fsynced
  per write; the state (:meth:`TPESearch.state_dict`: the batches asked, their positions,
  trial numbers and fitness, and the sampler's random states) goes to the caller's
  state.json after every ask and tell. :meth:`TPESearch.from_state` plus
  :meth:`TPESearch.open` continue the study bit for bit: the sampler's random states are
  restored, trials asked but never recorded in the state (a kill during an ask) are
  marked FAIL so that they cannot steer the sampler, and the batch is asked again.

The random states are those of the sampler's two NumPy RandomStates (TPE's own and its
start-up RandomSampler's), reached through attributes private to Optuna 5.0.0, which is why
requirements.txt pins that version exactly; so are the storage calls that store a report.
Optuna is imported lazily: reading a state (``reproduce status``) does not need it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from optimizer.box import unit_cube_dims

REPORTS = 10  # intermediate reports per wolf: one every 10% of its episodes
N_STARTUP_TRIALS = 10  # the sampler's random trials, and the pruner's trials before it judges
STUDY_NAME = "search"
JOURNAL = "optuna.journal"  # the study's file in a search directory
STATE_KIND = "tpe"
STATE_VERSION = 1


def warmup_steps(reports: int = REPORTS) -> int:
    """MedianPruner's n_warmup_steps: a third of a wolf's reports."""
    return reports // 3


def param_names(dims: int) -> list[str]:
    """The trial parameter of each unit-cube coordinate."""
    return [f"x{i:02d}" for i in range(dims)]


def report_episodes(episodes: int, reports: int = REPORTS) -> list[int]:
    """After which episode (1-based) each step 1..reports is reported: ceil(k x episodes /
    reports); with fewer episodes than reports, several steps share an episode."""
    return [max(1, -(-k * int(episodes) // reports)) for k in range(1, reports + 1)]


def median_thresholds(intermediate: list[dict], reports: int = REPORTS,
                      n_startup_trials: int = N_STARTUP_TRIALS,
                      n_warmup_steps: int | None = None) -> list[float | None]:
    """Per step 1..reports, the value MedianPruner compares a maximised trial's best
    intermediate value with, given the intermediate values ({step: value}) of the study's
    COMPLETE trials: None where it does not judge (fewer than n_startup_trials complete
    trials, or a step before n_warmup_steps), nan where it judges without a median (no
    complete trial reported that step: it then prunes only a trial whose best is nan),
    else the median (numpy's nanpercentile 50) of the values at that step."""
    warm = warmup_steps(reports) if n_warmup_steps is None else n_warmup_steps
    out: list[float | None] = []
    for step in range(1, reports + 1):
        if not intermediate or len(intermediate) < n_startup_trials or step < warm:
            out.append(None)
            continue
        values = [iv[step] for iv in intermediate if step in iv]
        out.append(float(np.nanpercentile(np.array(values, dtype=float), 50)) if values
                   else math.nan)
    return out


def pruned_at(values: list[float], thresholds: list[float | None] | None) -> int | None:
    """The first step (1-based) at which MedianPruner prunes a maximised trial that
    reported `values` at steps 1, 2, ...: its best value so far (nanmax) is nan, or below
    that step's threshold. None if it is never pruned (or `thresholds` is None)."""
    if not thresholds:
        return None
    best = -math.inf
    seen = False
    for step, value in enumerate(values, start=1):
        if not math.isnan(value):
            best, seen = max(best, value), True
        threshold = thresholds[step - 1] if step <= len(thresholds) else None
        if threshold is None:
            continue
        if not seen or (not math.isnan(threshold) and best < threshold):
            return step
    return None


def _enc(x: float) -> Any:
    return x if math.isfinite(x) else str(x)


def _dec(x: Any) -> float:
    return float(x)


def _rng_state(rs: np.random.RandomState) -> list:
    name, keys, pos, has_gauss, cached = rs.get_state()
    return [name, [int(k) for k in keys], int(pos), int(has_gauss), float(cached)]


def _set_rng_state(rs: np.random.RandomState, state: list) -> None:
    name, keys, pos, has_gauss, cached = state
    rs.set_state((name, np.array(keys, dtype=np.uint32), int(pos), int(has_gauss), float(cached)))


@dataclass
class TPEHistory:
    """The batches asked so far: ``positions`` (batches, wolves, dims) and, for the batches
    told, ``fitness`` (told, wolves), as the driver recorded them."""

    positions: np.ndarray
    fitness: np.ndarray


@dataclass
class TPEResult:
    history: TPEHistory


class TPESearch:
    """A TPE search over ``[0, 1]^dims`` in ``iterations`` batches of ``wolves`` trials, with
    the interface of optimizer.box.BoxSearch that the search driver uses (``new``, ``open``,
    ``ask``, ``pruning``, ``report``, ``tell``, ``state_dict``/``from_state``)."""

    FILES = (JOURNAL,)
    PRUNES = True
    ASK_CHANGES_STATE = True  # asking creates the batch's trials

    @classmethod
    def new(cls, lower, upper, wolves: int, iterations: int, seed: int) -> TPESearch:
        """A search of the unit cube (`lower` all 0, `upper` all 1) that maximises the fitness."""
        return cls(unit_cube_dims(lower, upper, "TPE"), wolves, iterations, seed)

    def __init__(self, dims: int, wolves: int, iterations: int, seed: int) -> None:
        for name, value in (("dims", dims), ("wolves", wolves), ("iterations", iterations)):
            if int(value) < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        self.dims, self.wolves, self.iterations = int(dims), int(wolves), int(iterations)
        self.seed = int(seed)
        self.reports = REPORTS
        self._iteration = 0
        self._positions: list[list[list[float]]] = []  # per batch asked
        self._trials: list[list[int]] = []  # trial numbers per batch asked
        self._fitness: list[list[float]] = []  # per batch told
        self._rng: list | None = None  # sampler random states after the last ask
        self._study = None
        self._sampler = None

    # -- read-only state ---------------------------------------------------

    @property
    def iteration(self) -> int:
        """The current batch = the number of batches told."""
        return self._iteration

    @property
    def done(self) -> bool:
        return self._iteration >= self.iterations

    @property
    def asked(self) -> bool:
        """Whether the current batch's trials exist (asked, not yet told)."""
        return len(self._positions) > self._iteration

    @property
    def batch_drawn(self) -> bool:
        """Whether the current batch's positions exist: once it is asked."""
        return self.asked

    def result(self) -> TPEResult:
        n, d = self.wolves, self.dims
        pos = np.array(self._positions, dtype=float).reshape(-1, n, d)
        fit = np.array(self._fitness, dtype=float).reshape(-1, n)
        return TPEResult(TPEHistory(pos, fit))

    def state_dict(self) -> dict[str, Any]:
        """The state as JSON data (non-finite fitness as strings)."""
        return {"kind": STATE_KIND, "version": STATE_VERSION, "dims": self.dims,
                "wolves": self.wolves, "iterations": self.iterations, "seed": self.seed,
                "reports": self.reports, "iteration": self._iteration,
                "positions": self._positions, "trials": self._trials,
                "fitness": [[_enc(f) for f in batch] for batch in self._fitness],
                "sampler_rng": self._rng}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> TPESearch:
        """The search of a :meth:`state_dict` (without its study: :meth:`open` attaches it)."""
        try:
            if state.get("kind") != STATE_KIND:
                raise ValueError(f"not a TPE search state (kind {state.get('kind')!r})")
            self = cls(state["dims"], state["wolves"], state["iterations"], state["seed"])
            self.reports = int(state["reports"])
            self._iteration = int(state["iteration"])
            self._positions = [[[float(u) for u in p] for p in b] for b in state["positions"]]
            self._trials = [[int(t) for t in b] for b in state["trials"]]
            self._fitness = [[_dec(f) for f in b] for b in state["fitness"]]
            self._rng = state["sampler_rng"]
        except (KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"malformed TPE search state ({exc!r})") from None
        told, asked = len(self._fitness), len(self._positions)
        if (told != self._iteration or asked not in (told, told + 1) or len(self._trials) != asked
                or any(len(b) != self.wolves or any(len(p) != self.dims for p in b)
                       for b in self._positions)):
            raise ValueError("inconsistent TPE search state (batches asked, told, trials)")
        return self

    # -- the study -----------------------------------------------------------

    def open(self, directory: str | os.PathLike | None, create: bool) -> list[str]:
        """Attach the study in ``directory/JOURNAL`` (a new one when `create`), restore the
        sampler's random states and mark FAIL any trial the state never recorded; returns
        notes (one line each) on what it repaired. ``directory`` None: a new study held in
        memory only (same trials, nothing written)."""
        import optuna
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend
        from optuna.trial import TrialState

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        if directory is None:
            if not create or self._positions:
                raise ValueError("a TPE search held in memory only starts new")
            journal, notes, storage = "memory", [], optuna.storages.InMemoryStorage()
        else:
            journal = os.path.join(os.fspath(directory), JOURNAL)
            notes = _repair_journal(journal)
            storage = JournalStorage(JournalFileBackend(os.fspath(journal)))
        self._sampler = optuna.samplers.TPESampler(n_startup_trials=N_STARTUP_TRIALS,
                                                   multivariate=True, seed=self.seed)
        pruner = optuna.pruners.MedianPruner(n_startup_trials=N_STARTUP_TRIALS,
                                             n_warmup_steps=warmup_steps(self.reports))
        if create:
            self._study = optuna.create_study(study_name=STUDY_NAME, storage=storage,
                                              sampler=self._sampler, pruner=pruner,
                                              direction="maximize")
        else:
            try:
                self._study = optuna.load_study(study_name=STUDY_NAME, storage=storage,
                                                sampler=self._sampler, pruner=pruner)
            except KeyError:
                raise ValueError(f"{journal} holds no study {STUDY_NAME!r}") from None
        if self._rng is not None:
            self._set_sampler_rng(self._rng)
        trials = self._study.get_trials(deepcopy=False)
        known = {t for batch in self._trials for t in batch}
        names = param_names(self.dims)
        for batch, numbers in zip(self._positions, self._trials):
            for position, number in zip(batch, numbers):
                if number >= len(trials) or [trials[number].params.get(n) for n in names] != position:
                    raise ValueError(f"{journal}: trial {number} is not the search's trial")
        stale = [t for t in trials if t.number not in known and t.state == TrialState.RUNNING]
        for t in stale:
            self._study.tell(t.number, state=TrialState.FAIL)
        if stale:
            notes.append(f"note: {len(stale)} trial(s) of {journal} were asked but never recorded "
                         "(stopped while asking); marked FAIL and asked again")
        return notes

    def _sampler_rng(self) -> list:
        return [_rng_state(self._sampler._rng.rng),
                _rng_state(self._sampler._random_sampler._rng.rng)]

    def _set_sampler_rng(self, states: list) -> None:
        _set_rng_state(self._sampler._rng.rng, states[0])
        _set_rng_state(self._sampler._random_sampler._rng.rng, states[1])

    def _need_study(self) -> None:
        if self._study is None:
            raise ValueError("the TPE search has no study: call open() first")

    def ask(self) -> np.ndarray:
        """The current batch's positions (wolves x dims); its trials are created the first
        time it is asked (asking again returns the same positions)."""
        if self.done:
            raise ValueError("the search is done: every batch has been told")
        if not self.asked:
            self._need_study()
            names = param_names(self.dims)
            batch, numbers = [], []
            for _ in range(self.wolves):
                trial = self._study.ask()
                batch.append([float(trial.suggest_float(n, 0.0, 1.0)) for n in names])
                numbers.append(trial.number)
            self._positions.append(batch)
            self._trials.append(numbers)
            self._rng = self._sampler_rng()
        return np.array(self._positions[self._iteration], dtype=float)

    def thresholds(self) -> list[float | None]:
        """The pruning thresholds of the current batch's wolves, per report step (see
        :func:`median_thresholds`), from the study's COMPLETE trials: those of earlier
        batches, since a batch's own trials are told at its end."""
        from optuna.trial import TrialState

        self._need_study()
        complete = self._study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        return median_thresholds([dict(t.intermediate_values) for t in complete], self.reports)

    def pruning(self) -> dict:
        """What the current batch's wolves are judged against while they train: the number of
        reports a wolf makes and the thresholds per report step (:meth:`thresholds`)."""
        return {"reports": self.reports, "thresholds": self.thresholds()}

    def report(self, wolf: int, values: list[float]) -> None:
        """Wolf `wolf`'s intermediate values (steps 1, 2, ...) to its trial; steps already
        stored (reported before a kill) are left as they are."""
        self._need_study()
        number = self._trials[self._iteration][wolf]
        trial = self._study.get_trials(deepcopy=False)[number]
        storage = self._study._storage
        for step, value in enumerate(values, start=1):
            if step not in trial.intermediate_values:
                storage.set_trial_intermediate_value(trial._trial_id, step, float(value))

    def tell(self, fitness: Any, statuses: list[str] | None = None) -> None:
        """Tell the current batch, in trial order: status ``ok`` COMPLETE with its fitness,
        ``pruned`` PRUNED (Optuna takes its last intermediate value), anything else FAIL.
        A trial already finished (told before a kill) is left as it is."""
        from optuna.trial import TrialState

        self._need_study()
        if not self.asked:
            raise ValueError("tell() before ask()")
        fitness = [float(f) for f in np.asarray(fitness, dtype=float).reshape(-1)]
        if statuses is None or len(fitness) != self.wolves or len(statuses) != self.wolves:
            raise ValueError(f"tell() needs {self.wolves} fitness values and statuses")
        trials = self._study.get_trials(deepcopy=False)
        for number, value, status in zip(self._trials[self._iteration], fitness, statuses):
            if trials[number].state != TrialState.RUNNING:
                continue
            if status == "ok" and math.isfinite(value):
                self._study.tell(number, value)
            elif status == "pruned":
                self._study.tell(number, state=TrialState.PRUNED)
            else:
                self._study.tell(number, state=TrialState.FAIL)
        self._fitness.append(fitness)
        self._iteration += 1

    def pending_positions(self) -> np.ndarray:
        """For cost estimates without the study (`reproduce status`): the current batch's
        positions if asked, else a uniform draw fixed by the seed and batch."""
        if self.asked:
            return np.array(self._positions[self._iteration], dtype=float)
        rng = np.random.default_rng([self.seed, self._iteration])
        return rng.uniform(size=(self.wolves, self.dims))


def _repair_journal(journal) -> list[str]:
    """Cut an unfinished last line (written when the search was killed: Optuna would fail
    on the next line appended after it) and remove a lock left by a killed writer (one
    search directory has one driver)."""
    notes = []
    path = os.fspath(journal)
    if os.path.exists(path):
        with open(path, "rb") as fh:
            data = fh.read()
        if data and not data.endswith(b"\n"):
            with open(path, "r+b") as fh:
                fh.truncate(data.rfind(b"\n") + 1)
            notes.append(f"note: dropped the unfinished last line of {path}")
    lock = path + ".lock"
    if os.path.lexists(lock):
        os.remove(lock)
        notes.append(f"note: removed {lock}, left by a killed search")
    return notes
