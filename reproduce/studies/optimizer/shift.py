"""Does the optimizer favour where the box puts its optimum? The shift test of GWO and random
search on benchmark functions, with no training: `reproduce shift-test` writes
results/tables/shift.md.

Two measurements, both minimisation with the optimizers of `optimizer/`:

* **Shift.** Each benchmark function f of FUNCTIONS (optimum value 0, at the origin or at
  (1, ..., 1)) is minimised as it is and shifted, f_s(x) = f(x - o), with o drawn uniformly
  from [-0.8 b, 0.8 b]^d for the function's box [-b, b]^d (the same o for every run; the box
  is unchanged, so the shifted optimum stays inside it). A method's error on a run is its
  best value (the optimum is 0), floored at ERROR_FLOOR, the tolerance below which a run
  counts as solved. Per function, the ratio is the geometric mean of the shifted runs'
  errors over that of the unshifted runs'; across functions, the geometric mean of the
  ratios. A method whose ratio is far above 1 finds the optimum where it sits at the origin
  of the box, not where it sits elsewhere (Kudela, Nature Machine Intelligence 2022, counts
  a method as centre-biased above 10).
* **Reflection, in the unit cube** (where the search's hyperparameters live: the origin is
  every hyperparameter's lower bound): the sphere sum_i (x_i - u)^2 on [0, 1]^d with its
  optimum at u in every coordinate, for each u of REFLECTION_POINTS; the same function with
  the optimum at 1 - u is its mirror image, so an unbiased method scores both alike.

Every run has its own seed; the table regenerates byte for byte for the same settings.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ERROR_FLOOR = 1e-8
SHIFT_SEED = 0x5417
REFLECTION_POINTS = (0.02, 0.1, 0.3, 0.5, 0.7, 0.9, 0.98)


def _sphere(x):
    return np.sum(x ** 2, axis=1)


def _schwefel_222(x):
    a = np.abs(x)
    return np.sum(a, axis=1) + np.prod(a, axis=1)


def _schwefel_12(x):
    return np.sum(np.cumsum(x, axis=1) ** 2, axis=1)


def _schwefel_221(x):
    return np.max(np.abs(x), axis=1)


def _rosenbrock(x):
    return np.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (x[:, :-1] - 1.0) ** 2, axis=1)


def _step(x):
    return np.sum(np.floor(x + 0.5) ** 2, axis=1)


def _quartic(x):
    return np.sum(np.arange(1, x.shape[1] + 1) * x ** 4, axis=1)


def _rastrigin(x):
    return np.sum(x ** 2 - 10.0 * np.cos(2 * np.pi * x), axis=1) + 10.0 * x.shape[1]


def _ackley(x):
    d = x.shape[1]
    return (-20.0 * np.exp(-0.2 * np.sqrt(np.sum(x ** 2, axis=1) / d))
            - np.exp(np.sum(np.cos(2 * np.pi * x), axis=1) / d) + 20.0 + np.e)


def _griewank(x):
    i = np.sqrt(np.arange(1, x.shape[1] + 1))
    return np.sum(x ** 2, axis=1) / 4000.0 - np.prod(np.cos(x / i), axis=1) + 1.0


def _zakharov(x):
    s = np.sum(0.5 * np.arange(1, x.shape[1] + 1) * x, axis=1)
    return np.sum(x ** 2, axis=1) + s ** 2 + s ** 4


def _different_powers(x):
    return np.sum(np.abs(x) ** np.arange(2, x.shape[1] + 2), axis=1)


def _elliptic(x):
    d = x.shape[1]
    return np.sum(1e6 ** (np.arange(d) / max(d - 1, 1)) * x ** 2, axis=1)


def _levy(x):
    w = 1.0 + (x - 1.0) / 4.0
    head = np.sin(np.pi * w[:, 0]) ** 2
    mid = np.sum((w[:, :-1] - 1.0) ** 2 * (1.0 + 10.0 * np.sin(np.pi * w[:, :-1] + 1.0) ** 2), axis=1)
    tail = (w[:, -1] - 1.0) ** 2 * (1.0 + np.sin(2 * np.pi * w[:, -1]) ** 2)
    return head + mid + tail


@dataclass(frozen=True)
class Function:
    name: str
    f: Callable[[np.ndarray], np.ndarray]
    bound: float  # the box is [-bound, bound]^d
    optimum: float  # every coordinate of the unshifted optimum (0 or 1)


FUNCTIONS = (
    Function("sphere", _sphere, 100.0, 0.0),
    Function("Schwefel 2.22", _schwefel_222, 10.0, 0.0),
    Function("Schwefel 1.2", _schwefel_12, 100.0, 0.0),
    Function("Schwefel 2.21", _schwefel_221, 100.0, 0.0),
    Function("Rosenbrock", _rosenbrock, 30.0, 1.0),
    Function("step", _step, 100.0, 0.0),
    Function("quartic", _quartic, 1.28, 0.0),
    Function("Rastrigin", _rastrigin, 5.12, 0.0),
    Function("Ackley", _ackley, 32.0, 0.0),
    Function("Griewank", _griewank, 600.0, 0.0),
    Function("Zakharov", _zakharov, 10.0, 0.0),
    Function("sum of different powers", _different_powers, 1.0, 0.0),
    Function("elliptic", _elliptic, 100.0, 0.0),
    Function("Levy", _levy, 10.0, 1.0),
)


@dataclass(frozen=True)
class Settings:
    dims: int = 30
    wolves: int = 30
    iterations: int = 500
    runs: int = 20
    # the reflection test: the search's own scale (14 dimensions of optimizer/space.toml,
    # the paper's 20 wolves x 100 iterations)
    cube_dims: int = 14
    cube_wolves: int = 20
    cube_iterations: int = 100


METHODS = ("gwo", "random")


def minimise(method: str, f, lower, upper, wolves: int, iterations: int, seed: int) -> float:
    """The best (lowest) value `method` finds for `f` in the box."""
    from optimizer.gwo import gwo
    from optimizer.random_search import random_search

    run = gwo if method == "gwo" else random_search
    return float(run(f, lower, upper, wolves, iterations, seed, False).best_fitness)


def shift_vector(fn: Function, dims: int) -> np.ndarray:
    """The function's fixed shift o, uniform in [-0.8 b, 0.8 b]^d (b its bound) and placed
    so that the shifted optimum, o + the unshifted one, stays inside the box."""
    rng = np.random.default_rng([SHIFT_SEED, FUNCTIONS.index(fn), dims])
    return rng.uniform(-0.8 * fn.bound, 0.8 * fn.bound - fn.optimum, dims)


def _shifted(f, o, x):
    return f(x - o)


def _cube_sphere(u, x):
    return np.sum((x - u) ** 2, axis=1)


def _errors(method, f, lower, upper, wolves, iterations, runs, seed0) -> np.ndarray:
    return np.maximum([minimise(method, f, lower, upper, wolves, iterations, seed0 + r)
                       for r in range(runs)], ERROR_FLOOR)


def geomean(values) -> float:
    return float(math.exp(np.mean(np.log(np.asarray(values, dtype=float)))))


def shift_rows(settings: Settings = Settings(), functions=FUNCTIONS) -> list[dict]:
    """Per function and method: the geometric-mean error unshifted and shifted, and their ratio."""
    rows = []
    d = settings.dims
    for k, fn in enumerate(functions):
        lower, upper = np.full(d, -fn.bound), np.full(d, fn.bound)
        o = shift_vector(fn, d)
        shifted = functools.partial(_shifted, fn.f, o)
        for method in METHODS:
            plain = _errors(method, fn.f, lower, upper, settings.wolves, settings.iterations,
                            settings.runs, 1000 * k)
            moved = _errors(method, shifted, lower, upper, settings.wolves, settings.iterations,
                            settings.runs, 1000 * k + 500)
            rows.append({"function": fn.name, "method": method, "unshifted": geomean(plain),
                         "shifted": geomean(moved), "ratio": geomean(moved) / geomean(plain)})
    return rows


def reflection_rows(settings: Settings = Settings(), points=REFLECTION_POINTS) -> list[dict]:
    """Per optimum u (every coordinate) and method: the geometric-mean error of the sphere in
    the unit cube."""
    d = settings.cube_dims
    lower, upper = np.zeros(d), np.ones(d)
    rows = []
    for j, u in enumerate(points):
        f = functools.partial(_cube_sphere, u)
        for method in METHODS:
            errors = _errors(method, f, lower, upper, settings.cube_wolves, settings.cube_iterations,
                             settings.runs, 100_000 + 1000 * j)
            rows.append({"u": u, "method": method, "error": geomean(errors)})
    return rows


def _e(v: float) -> str:
    return f"{v:.1e}"


def shift_markdown(settings: Settings = Settings()) -> str:
    from reproduce.report.markdown import md_table

    shift = shift_rows(settings)
    by = {(r["function"], r["method"]): r for r in shift}
    names = [fn.name for fn in FUNCTIONS]
    md = ("# Does the optimizer favour where the box puts its optimum?\n\n"
          f"Written by `reproduce shift-test`; no training. {len(FUNCTIONS)} benchmark functions "
          f"in {settings.dims} dimensions, {settings.runs} runs each, GWO ({settings.wolves} wolves x "
          f"{settings.iterations} iterations) and random search (the same number of draws), "
          "minimising each function as it is (its optimum at the origin of its box, or at "
          "(1, ..., 1) for Rosenbrock and Levy) and shifted by a fixed random vector inside the "
          f"box. Error: a run's best value, floored at {ERROR_FLOOR:g}; each cell is the geometric "
          "mean over the runs; ratio = shifted over unshifted.\n\n## Shift\n\n")
    body = [[n, _e(by[(n, "gwo")]["unshifted"]), _e(by[(n, "gwo")]["shifted"]),
             f"{by[(n, 'gwo')]['ratio']:.3g}", _e(by[(n, "random")]["unshifted"]),
             _e(by[(n, "random")]["shifted"]), f"{by[(n, 'random')]['ratio']:.3g}"] for n in names]
    ratios = {m: geomean([by[(n, m)]["ratio"] for n in names]) for m in METHODS}
    body.append(["**geometric mean of the ratios**", "", "", f"**{ratios['gwo']:.3g}**", "", "",
                 f"**{ratios['random']:.3g}**"])
    md += md_table(["function", "GWO unshifted", "GWO shifted", "GWO ratio", "random unshifted",
                    "random shifted", "random ratio"], body)
    refl = reflection_rows(settings)
    rb = {(r["u"], r["method"]): r["error"] for r in refl}
    md += ("\n## Reflection in the unit cube\n\n"
           f"The sphere sum_i (x_i - u)^2 on [0, 1]^{settings.cube_dims}, its optimum at u in every "
           f"coordinate; GWO with {settings.cube_wolves} wolves x {settings.cube_iterations} "
           "iterations (the paper's), random search with as many draws, "
           f"{settings.runs} runs. u and 1 - u are mirror images of one problem.\n\n")
    md += md_table(["u", "GWO error", "random error"],
                   [[f"{u:g}", _e(rb[(u, "gwo")]), _e(rb[(u, "random")])] for u in REFLECTION_POINTS])
    pairs = [(u, 1 - u) for u in REFLECTION_POINTS if u < 0.5]
    gwo_mirror = geomean([rb[(round(hi, 10), "gwo")] / rb[(lo, "gwo")] for lo, hi in pairs
                          if (round(hi, 10), "gwo") in rb])
    rnd_mirror = geomean([rb[(round(hi, 10), "random")] / rb[(lo, "random")] for lo, hi in pairs
                          if (round(hi, 10), "random") in rb])
    md += (f"\nError near the upper corner over the error near the lower corner (u > 0.5 over its "
           f"mirror 1 - u, geometric mean over the pairs): GWO {gwo_mirror:.3g}, random search "
           f"{rnd_mirror:.3g}.\n")
    return md


def write_shift(out_dir=None, settings: Settings = Settings()) -> Path:
    out = Path(out_dir) if out_dir is not None else Path("results") / "tables"
    out.mkdir(parents=True, exist_ok=True)
    path = out / "shift.md"
    path.write_text(shift_markdown(settings))
    return path
