"""Which hyperparameters matter: an importance for every searched dimension of
`optimizer/space.toml`, from the wolves of stored searches, with Optuna's evaluators
(`reproduce importance`, `make importance`). It trains nothing.

* **The samples** (:data:`SAMPLES`). The primary sample of an env is random-search wolves,
  which are iid uniform draws of the space, the sample an importance analysis assumes: the
  tuner study's random searches, 3 search seeds pooled, each read at its budget N
  (its evaluations in generation order that fit in N), on MountainCar and on 2DRobot with
  the scaled observation; and the random search on the paper's own 2DRobot once it is
  stored. The paper-scale GWO searches' 2,000 wolves per env are reported
  beside them, labelled as a clustered sample: GWO's wolves gather round its leaders.
* **The fitnesses.** `train` is the paper's fitness, the training's mean return (wolves.csv's
  `train_return`, or `fitness` in a search older than `--fitness`); `eval` is the mean
  return of the noiseless evaluation after training (`eval_return`), which only searches
  made with `--fitness` record. Each sample is ranked under every fitness it records, side
  by side. A wolf counts if it finished (status `ok`): pruned TPE wolves and failed ones
  are left out.
* **The evaluator** (:func:`ped_anova`): PED-ANOVA (Watanabe et al., IJCAI 2023; Optuna's
  default), with its top quantile 0.1: how much each dimension's distribution among the
  sample's best 10% of wolves differs from its distribution over the whole sample. The
  outcomes here are all-or-nothing (a wolf learns or does not), so the question a user
  tuning DDPG asks is what sets the best wolves apart, which is the question PED-ANOVA
  answers. It fits no model and draws nothing, so it needs no seed, and it takes about
  0.1 s on 400 wolves, which makes a bootstrap affordable.
* **The interval**: a percentile bootstrap over wolves (:data:`BOOTSTRAP` resamples with
  replacement, generator seed :data:`BOOTSTRAP_SEED`), each resample ranked afresh, so a
  dimension's interval says how much its importance depends on which wolves were drawn.
  It assumes iid wolves, so the clustered samples get a point estimate only. Each
  resample is a new in-memory study, and Optuna copies every trial into it (about 0.5 ms
  a trial), which is what bounds the resamples.
* **A second opinion** (:func:`fanova`): fANOVA (Hutter et al., ICML 2014) on the uniform
  samples, the share of the fitness's variance over the whole space that each dimension
  explains, from a random forest (Optuna's defaults: 64 trees, seed 0; scikit-learn). It
  costs about 5 s per fit on 400 wolves and 100 s on 2,000, so it gets a point estimate
  only, and not on the clustered samples.

Importances are normalised to sum to 1 over the 14 dimensions, so an even share is 1/14 =
0.07; a dimension *stands out* when its interval's lower end lies above that share.

reproduce.studies.importance.report writes the rankings as importance.md and
importance.png:

    reproduce importance [--results DIR] [--out DIR] [--figures DIR] [--readme FILE ...]
        -> DIR/tables/importance.md, figures/importance.png
    reproduce importance --search SEARCH_DIR      (one search anywhere, printed)
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reproduce.results.tree import ResultsError, SearchLog, load_search
from reproduce.search.schema import FITNESSES
from reproduce.studies.tuners.plan import FULL, PAPER_OBS, ROUND2, searches

TOP_QUANTILE = 0.1      # PED-ANOVA's target quantile: the sample's best 10% of wolves
BOOTSTRAP = 100         # resamples of the wolves behind each interval (about 30 s per 400 wolves)
BOOTSTRAP_SEED = 0
CONFIDENCE = 0.95
FANOVA_SEED = 0
MIN_WOLVES = 50         # fewer finished wolves: no importance (the best 10% would be < 5)


@dataclass(frozen=True)
class Sample:
    """A set of stored searches whose wolves are ranked together, per fitness: `searches`
    maps a fitness to the searches (folders under results/search/<env>/) read for it."""

    env_id: str
    name: str     # a column's name in importance.md, e.g. "random search"
    label: str    # what the sample is, in its line of importance.md's list of samples
    searches: dict
    clustered: bool = False


def _benchmark_random(plan, env_id: str) -> tuple[str, ...]:
    """The random searches of one tuner plan (a round of the benchmark, or the paper-obs round) on one env."""
    return tuple(s.key for s in searches(plan) if s.env_id == env_id and s.method == "random")


def _samples() -> tuple[Sample, ...]:
    mc, ra = "MountainCarContinuous-v0", "RobotArm-v0"
    return (
        Sample(mc, "random search", "the tuner study's random searches, 3 search seeds "
               "pooled, each at N = 20 M env steps",
               {"train": _benchmark_random(FULL, mc), "eval": _benchmark_random(ROUND2, mc)}),
        Sample(mc, "GWO (clustered)", "the paper-scale GWO search (20 x 100), a clustered sample",
               {"train": ("gwo-paper",)}, clustered=True),
        Sample(ra, "random search, scaled obs", "the tuner study's random searches, 3 "
               "search seeds pooled, each at N = 20 M env steps",
               {"train": _benchmark_random(FULL, ra)}),
        Sample(ra, "random search, paper's obs", "the random search on the paper's own "
               "2DRobot at N = 160 M env steps",
               {f: _benchmark_random(PAPER_OBS, ra) for f in FITNESSES}),
        Sample(ra, "GWO (clustered), paper's obs", "the paper-scale GWO search (20 x 100), a "
               "clustered sample", {"train": ("gwo-paper",)}, clustered=True),
    )


SAMPLES = _samples()


# -- reading wolves ---------------------------------------------------------------------


def observation(log: SearchLog) -> str:
    """The observation a search trained on, as a label: 2DRobot's scaled one (a deviation)
    or the paper's; MountainCar has only gymnasium's."""
    if log.env_id != "RobotArm-v0":
        return "gymnasium's observation"
    sets = {str(v).replace(" ", "").lower() for v in log.settings.get("sets") or []}
    return "scaled observation" if "env_options.scale_obs=true" in sets else "paper's observation"


def fitness_column(log: SearchLog, fitness: str) -> str | None:
    """wolves.csv's column holding `fitness` for this search; None if it does not record it
    (a search older than `--fitness` records only the train fitness, as `fitness`)."""
    if fitness == "eval":
        return "eval_return" if "eval_return" in log.columns else None
    if "train_return" in log.columns:
        return "train_return"
    return "fitness" if log.settings.get("fitness") in (None, "train") else None


def _status(log: SearchLog) -> str:
    """"completed", or how far a search still running or stopped has come."""
    if log.completed:
        return "completed"
    budget = log.settings.get("budget_env_steps")
    steps = f", {log.env_steps or 0:,} of {budget:,} env steps" if budget else ""
    return f"{log.manifest.get('status') or 'in progress'}: {len(log.rows)} evaluations{steps}"


def rows_at_budget(log: SearchLog) -> list[int]:
    """The rows of the search read at its budget N (settings.budget_env_steps): its
    evaluations in (iteration, wolf) order that fit in N; all rows without a budget."""
    rows = log.rows_within(log.settings.get("budget_env_steps") or None)
    if rows is None:
        raise ResultsError(f"malformed {log.path / 'wolves.csv'}: no env_steps column, so "
                           "its budget cannot be read")
    return rows


def wolves_text(n: int) -> str:
    """"1 wolf", "369 wolves"."""
    return f"{n} wolf" if n == 1 else f"{n} wolves"


@dataclass
class Wolves:
    """The finished wolves of one sample under one fitness: a row of dimension values and a
    fitness per wolf, and what they were read from."""

    space: object
    X: np.ndarray            # (wolves, dims), in dim order
    y: np.ndarray            # (wolves,)
    searches: list[str] = field(default_factory=list)  # "name (status)" of each search read
    observation: str = ""
    complete: bool = True    # every search of the sample stored and completed

    @property
    def n(self) -> int:
        return len(self.y)

    def count(self) -> str:
        """"369 wolves", or "52 wolves so far" while a search of the sample is missing or running."""
        return wolves_text(self.n) + ("" if self.complete else " so far")


def sample_wolves(log: SearchLog, fitness: str, space=None) -> tuple[np.ndarray, np.ndarray]:
    """(X, y) of the search's finished wolves (status `ok`, finite fitness) at its budget:
    pruned and failed wolves are left out. Empty arrays if it does not record `fitness`."""
    space = space or log.search_space()
    column = fitness_column(log, fitness)
    kept, y = log.finished(rows_at_budget(log), column) if column else ([], np.array([]))
    return log.dim_values(kept, space), y


def load_sample(results, sample: Sample, fitness: str) -> Wolves | None:
    """The sample's wolves under `fitness`, pooled over its stored searches that record it;
    None if none of them is stored or records it. Pooled searches must share a space."""
    found, space, obs, complete = [], None, "", True
    for name in sample.searches.get(fitness, ()):
        log = load_search(results, sample.env_id, name)
        complete = complete and log is not None and log.completed
        if log is None or fitness_column(log, fitness) is None:
            continue
        this = log.search_space()
        if space is not None and this.to_dict() != space.to_dict():
            raise ResultsError(f"{log.path}: another search space than the sample's other "
                               f"searches ({', '.join(n for n, *_ in found)})")
        space, obs = this, observation(log)
        found.append((name, _status(log), *sample_wolves(log, fitness, this)))
    if not found:
        return None
    return Wolves(space, np.concatenate([f[2] for f in found]), np.concatenate([f[3] for f in found]),
                  [f"`{n}` ({p})" for n, p, *_ in found], obs, complete)


# -- the evaluators -----------------------------------------------------------------------


def distributions(space) -> dict:
    """Optuna's distribution of every dimension, as the space draws it (log kinds as log)."""
    from optuna.distributions import FloatDistribution, IntDistribution

    return {name: (FloatDistribution(float(p.low), float(p.high), log=p.kind == "log")
                   if p.kind in ("float", "log") else
                   IntDistribution(int(p.low), int(p.high), log=p.kind == "log-int"))
            for name, p in zip(space.dim_names, space.dim_params)}


def _trials(space, X: np.ndarray, y: np.ndarray) -> list:
    """One COMPLETE Optuna trial per wolf, with the space's distributions."""
    import optuna

    dists = distributions(space)
    names = list(dists)
    ints = [not isinstance(d, optuna.distributions.FloatDistribution) for d in dists.values()]
    return [optuna.trial.create_trial(
        params={n: (int(v) if is_int else float(v)) for n, v, is_int in zip(names, x, ints)},
        distributions=dists, value=float(v)) for x, v in zip(X, y)]


def _importances(trials: list, names: list[str], evaluator) -> np.ndarray:
    """The evaluator's normalised importances (sum 1) of an in-memory study of `trials`
    (the fitness maximised), in the order of `names`."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    study = optuna.create_study(direction="maximize")
    study.add_trials(trials)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Optuna's experimental-feature warnings
        found = optuna.importance.get_param_importances(study, evaluator=evaluator, params=names)
    return np.array([float(found[n]) for n in names])


def ped_anova(space, X, y) -> np.ndarray:
    """PED-ANOVA's importance of each dimension for reaching the best TOP_QUANTILE of wolves."""
    from optuna.importance import PedAnovaImportanceEvaluator

    return _importances(_trials(space, X, y), space.dim_names,
                        PedAnovaImportanceEvaluator(target_quantile=TOP_QUANTILE))


def fanova(space, X, y, seed: int = FANOVA_SEED) -> np.ndarray:
    """fANOVA's importance of each dimension (its share of the fitness's variance)."""
    from optuna.importance import FanovaImportanceEvaluator

    return _importances(_trials(space, X, y), space.dim_names, FanovaImportanceEvaluator(seed=seed))


def bootstrap_interval(space, X, y, reps: int | None = None, seed: int = BOOTSTRAP_SEED,
                       confidence: float = CONFIDENCE) -> tuple[np.ndarray, np.ndarray]:
    """Percentile interval of each dimension's PED-ANOVA importance over `reps` resamples
    of the wolves with replacement."""
    from optuna.importance import PedAnovaImportanceEvaluator

    trials, names = _trials(space, X, y), space.dim_names
    reps = BOOTSTRAP if reps is None else reps
    rng = np.random.default_rng(seed)
    draws = np.array([
        _importances([trials[i] for i in rng.integers(0, len(trials), len(trials))], names,
                     PedAnovaImportanceEvaluator(target_quantile=TOP_QUANTILE))
        for _ in range(reps)])
    tail = 100 * (1 - confidence) / 2
    return np.percentile(draws, tail, axis=0), np.percentile(draws, 100 - tail, axis=0)


@dataclass
class Ranking:
    """One sample's importances under one fitness."""

    sample: Sample
    fitness: str
    wolves: Wolves
    point: np.ndarray | None = None   # PED-ANOVA on all wolves
    low: np.ndarray | None = None     # its bootstrap interval
    high: np.ndarray | None = None
    fanova: np.ndarray | None = None  # uniform samples only, like the interval

    @property
    def ranked(self) -> bool:
        return self.point is not None

    def rank(self) -> np.ndarray:
        """Each dimension's rank by PED-ANOVA importance (1 = most important; ties share
        the first place of their order by dimension)."""
        order = np.argsort(-self.point, kind="stable")
        ranks = np.empty(len(order), dtype=int)
        ranks[order] = np.arange(1, len(order) + 1)
        return ranks

    def top(self, k: int = 3) -> list[int]:
        return [int(i) for i in np.argsort(-self.point, kind="stable")[:k]]

    def stands_out(self) -> list[int]:
        """Dimensions whose interval lies above an even share (1/dims), most important
        first; none without an interval."""
        if self.low is None:
            return []
        even = 1.0 / len(self.point)
        return [i for i in self.top(len(self.point)) if self.low[i] > even]


def rank_sample(results, sample: Sample, fitness: str, reps: int | None = None) -> Ranking | None:
    """The sample's ranking under `fitness`; None if it has no stored search for it, and
    unranked (point None) with fewer than MIN_WOLVES finished wolves."""
    wolves = load_sample(results, sample, fitness)
    return None if wolves is None else _ranked(Ranking(sample, fitness, wolves), reps)


def _ranked(ranking: Ranking, reps: int | None) -> Ranking:
    """The ranking with its importances, once its sample has MIN_WOLVES finished wolves:
    PED-ANOVA's point estimate, and for a uniform sample its bootstrap interval and fANOVA
    (a bootstrap and a forest per sample of iid draws only)."""
    w = ranking.wolves
    if w.n >= MIN_WOLVES:
        ranking.point = ped_anova(w.space, w.X, w.y)
        if not ranking.sample.clustered:
            ranking.low, ranking.high = bootstrap_interval(w.space, w.X, w.y, reps)
            ranking.fanova = fanova(w.space, w.X, w.y)
    return ranking


def rank_search(path, reps: int | None = None) -> list[Ranking]:
    """The importances of one search anywhere (`reproduce importance --search DIR`), under
    every fitness it records: a random search's wolves as a uniform sample, any other
    method's as a clustered one (point estimates only)."""
    from reproduce.results.tree import read_search_dir

    if not (Path(path) / "wolves.csv").is_file():
        raise ResultsError(f"{path} is not a search directory: it has no wolves.csv")
    log = read_search_dir(path)
    method = log.settings.get("method", "gwo")
    sample = Sample(log.env_id, f"{method}, `{log.name}`" + ("" if method == "random" else " (clustered)"),
                    f"the search in {path}", {}, clustered=method != "random")
    space, rankings = log.search_space(), []
    for fitness in FITNESSES:
        if fitness_column(log, fitness) is None:
            continue
        X, y = sample_wolves(log, fitness, space)
        wolves = Wolves(space, X, y, [f"`{log.name}` ({_status(log)})"], observation(log), log.completed)
        rankings.append(_ranked(Ranking(sample, fitness, wolves), reps))
    if not rankings:
        raise ResultsError(f"{path}: its wolves.csv records no fitness to rank")
    return rankings


def any_stored(results, samples=SAMPLES) -> bool:
    """Whether any search of any sample is stored under results/search/."""
    return any((Path(results) / "search" / s.env_id / name).is_dir()
               for s in samples for names in s.searches.values() for name in names)


def rank_all(results, samples=SAMPLES, reps: int | None = None) -> list[Ranking]:
    """Every stored sample's ranking under every fitness it records."""
    found = [r for s in samples for f in FITNESSES if (r := rank_sample(results, s, f, reps))]
    if not found:
        wanted = sorted({f"{s.env_id}/{n}" for s in samples for names in s.searches.values()
                         for n in names})
        raise ResultsError(f"no stored searches to rank importances from under "
                           f"{Path(results) / 'search'} (expected any of: {', '.join(wanted)})")
    return found
