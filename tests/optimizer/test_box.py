"""Tests of optimizer.box, the ask/tell search both GWO and random search are built on, run
through both: exact save/restore, the callback, the ask/tell protocol and argument
checking."""

import json

import numpy as np
import pytest

from optimizer.gwo import GWO, gwo
from optimizer.random_search import RandomSearch


def sphere(X):
    return np.sum(X**2, axis=1)


# ---------------------------------------------------------------- save / restore


def _roundtrip(opt):
    text = json.dumps(opt.state_dict(), allow_nan=False)
    return type(opt).from_state(json.loads(text))


def _noisy(X):
    f = np.sum((X - 0.3) ** 2, axis=1) + np.sin(40 * X).sum(axis=1)
    f[0] = np.nan if X[0, 0] > 0.5 else f[0]  # exercises non-finite values in the state
    return f


def _assert_same_result(a, b):
    for x, y in [
        (a.best_position, b.best_position),
        (a.best_per_iteration, b.best_per_iteration),
        (a.history.positions, b.history.positions),
        (a.history.fitness, b.history.fitness),
    ]:
        assert x.shape == y.shape and x.tobytes() == y.tobytes()
    assert np.float64(a.best_fitness).tobytes() == np.float64(b.best_fitness).tobytes()


@pytest.mark.parametrize("cls", [GWO, RandomSearch])
@pytest.mark.parametrize("stop", [0, 5, 11])
@pytest.mark.parametrize("after_ask", [False, True])
def test_save_restore_midway_is_bit_identical(cls, stop, after_ask):
    kw = dict(lower=np.zeros(3), upper=np.ones(3), wolves=5, iterations=12, seed=7,
              maximize=False)
    ref = cls(**kw)
    ref_result = ref.run(_noisy)

    opt = cls(**kw)
    for _ in range(stop):
        opt.tell(_noisy(opt.ask()))
    if after_ask:
        opt.ask()
    opt = _roundtrip(opt)
    assert opt.iteration == stop
    result = opt.run(_noisy)
    _assert_same_result(ref_result, result)
    assert json.dumps(opt.state_dict()) == json.dumps(ref.state_dict())


def test_state_dict_is_plain_json_data():
    opt = GWO(np.zeros(2), np.ones(2), wolves=3, iterations=4, seed=0)
    opt.ask()
    opt.tell(np.ones(3))

    def walk(x):
        if isinstance(x, dict):
            assert all(isinstance(k, str) for k in x)
            for v in x.values():
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)
        else:
            assert x is None or type(x) in (int, float, str, bool), type(x)

    st = opt.state_dict()
    walk(st)
    assert st["rng"]["bit_generator"] == "PCG64"
    assert st["iteration"] == 1
    assert len(st["history"]["positions"]) == 1


def test_from_state_rejects_bad_states():
    st = GWO(0.0, 1.0, wolves=2, iterations=3).state_dict()
    with pytest.raises(ValueError, match="RandomSearch"):
        RandomSearch.from_state(st)
    bad = dict(st)
    del bad["positions"]
    with pytest.raises(ValueError, match="positions"):
        GWO.from_state(bad)
    bad = dict(st, positions=[[0.5]])
    with pytest.raises(ValueError, match="shape"):
        GWO.from_state(bad)


def test_callback_sees_every_iteration():
    seen = []
    gwo(sphere, -1.0, np.ones(2), wolves=3, iterations=6, seed=0, maximize=False,
        callback=lambda s: seen.append(s.iteration))
    assert seen == [1, 2, 3, 4, 5, 6]


# ---------------------------------------------------------------- bad arguments


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(lower=1.0, upper=1.0), "lower must be < upper"),
        (dict(lower=[0.0, 2.0], upper=[1.0, 1.0]), "dimension 1"),
        (dict(lower=[0.0, 0.0], upper=[1.0, 1.0, 1.0]), "dimensions"),
        (dict(lower=[], upper=[]), "at least one"),
        (dict(lower=-np.inf, upper=1.0), "finite"),
        (dict(lower=0.0, upper=1.0, wolves=0), "wolves"),
        (dict(lower=0.0, upper=1.0, wolves=2.5), "wolves"),
        (dict(lower=0.0, upper=1.0, iterations=0), "iterations"),
        (dict(lower=0.0, upper=1.0, seed=-1), "seed"),
        (dict(lower=0.0, upper=1.0, maximize="yes"), "maximize"),
    ],
)
@pytest.mark.parametrize("cls", [GWO, RandomSearch])
def test_bad_constructor_arguments(cls, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(**kwargs)


@pytest.mark.parametrize("cls", [GWO, RandomSearch])
def test_ask_tell_protocol_errors(cls):
    opt = cls(0.0, 1.0, wolves=3, iterations=2, seed=0)
    with pytest.raises(ValueError, match="ask"):
        opt.tell([1.0, 2.0, 3.0])  # tell before ask
    opt.ask()
    with pytest.raises(ValueError, match="shape"):
        opt.tell([1.0, 2.0])
    with pytest.raises(ValueError, match="shape"):
        opt.tell(np.ones((3, 1)))
    with pytest.raises(ValueError, match="numbers"):
        opt.tell(["a", "b", "c"])
    assert opt.iteration == 0  # rejected tells change nothing
    opt.tell([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="once per iteration"):
        opt.tell([1.0, 2.0, 3.0])  # tell twice
    opt.ask()
    opt.tell(0.5 * np.ones(3))
    assert opt.done
    with pytest.raises(ValueError, match="done"):
        opt.ask()
    with pytest.raises(ValueError, match="done"):
        opt.tell([1.0, 2.0, 3.0])


def test_fitness_function_of_wrong_shape_raises():
    with pytest.raises(ValueError, match="one value per wolf"):
        gwo(lambda X: X, 0.0, np.ones(2), wolves=4, iterations=3)
    with pytest.raises(ValueError, match="callable"):
        gwo(None, 0.0, 1.0)
