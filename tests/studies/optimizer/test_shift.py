"""The optimizers' shift test (reproduce.studies.optimizer.shift): every benchmark function is 0 at
its optimum and above it elsewhere; a shift keeps the optimum inside the box; random search
is blind to where the optimum sits and GWO is not (measured, with bounds that could fail);
and the table regenerates byte for byte."""

import numpy as np
import pytest

from reproduce.studies.optimizer.shift import (
    FUNCTIONS,
    Settings,
    reflection_rows,
    shift_markdown,
    shift_rows,
    shift_vector,
)


@pytest.mark.parametrize("fn", FUNCTIONS, ids=lambda fn: fn.name)
def test_each_function_is_zero_at_its_optimum_and_positive_around_it(fn):
    d = 30
    at = np.full((1, d), fn.optimum)
    assert fn.f(at)[0] == pytest.approx(0.0, abs=1e-12)
    rng = np.random.default_rng(1)
    near = at + rng.uniform(0.6, 0.9, (5, d)) * rng.choice([-1, 1], (5, d))  # off every integer
    assert np.all(fn.f(near) > 0)
    o = shift_vector(fn, d)
    moved = at + o  # the shifted function's optimum
    assert np.all(np.abs(moved) <= fn.bound)
    assert fn.f(moved - o)[0] == pytest.approx(0.0, abs=1e-12)


def test_random_search_is_blind_to_the_shift_and_gwo_is_not():
    """On the 10-D sphere (10 wolves x 50 iterations, 5 runs): random search's error is the
    same shifted or not (ratio within 2x), GWO's is at least 10x worse shifted."""
    rows = {r["method"]: r for r in shift_rows(Settings(dims=10, wolves=10, iterations=50, runs=5),
                                                FUNCTIONS[:1])}
    assert 0.5 < rows["random"]["ratio"] < 2.0, rows["random"]
    assert rows["gwo"]["ratio"] > 10.0, rows["gwo"]


def test_gwo_finds_the_lower_corner_better_than_its_mirror_image():
    """The sphere in [0, 1]^14 (the search's 20 wolves x 100 iterations, 5 runs) with its
    optimum at 0.02 and at 0.98 in every coordinate: GWO's error is at least 2x lower near
    the lower corner; random search's two errors are within 2x of each other."""
    err = {(r["u"], r["method"]): r["error"] for r in reflection_rows(Settings(runs=5), (0.02, 0.98))}
    assert err[(0.98, "gwo")] / err[(0.02, "gwo")] > 2.0, err
    assert 0.5 < err[(0.98, "random")] / err[(0.02, "random")] < 2.0, err


def test_the_table_regenerates_byte_for_byte():
    s = Settings(dims=5, wolves=5, iterations=10, runs=2, cube_dims=4, cube_wolves=5, cube_iterations=10)
    first = shift_markdown(s)
    assert first == shift_markdown(s)
    assert first.count("\n| ") >= len(FUNCTIONS) + 7 and "geometric mean of the ratios" in first


def test_the_stored_shift_table_is_what_shift_test_writes(tmp_path):
    """Golden snapshot: results/tables/shift.md is byte for byte what `reproduce shift-test`
    (20 runs per function, method and variant, fixed seeds) writes; `make shift` rewrites it
    on purpose."""
    from testroot import ROOT

    from reproduce.studies.optimizer.shift import Settings, write_shift

    path = write_shift(tmp_path, Settings(runs=20))
    assert path.read_text() == (ROOT / "results" / "tables" / "shift.md").read_text()
