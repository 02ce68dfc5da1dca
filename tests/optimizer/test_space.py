"""Tests of optimizer.space: the packaged search space, unit-cube decoding and
encoding, uniform integer bins, and validation of malformed space files."""

import math
from collections import Counter

import numpy as np
import pytest

from optimizer.space import DEFAULT_SPACE_PATH, SearchSpace

NAMES = [
    "episodes", "time_steps", "exploration", "critic_lr", "actor_lr", "gamma",
    "memory_size", "tau", "critic_layers", "actor_layers", "batch_size", "noise_std",
]
LOWS = dict(episodes=100, time_steps=100, exploration=0.0, critic_lr=1e-4,
            actor_lr=1e-4, gamma=0.90, memory_size=10000, tau=1e-4,
            critic_layers=[8, 8], actor_layers=[8, 8], batch_size=32, noise_std=0.05)
HIGHS = dict(episodes=1000, time_steps=500, exploration=0.3, critic_lr=1e-2,
             actor_lr=1e-2, gamma=0.999, memory_size=100000, tau=1e-2,
             critic_layers=[128, 128], actor_layers=[128, 128], batch_size=256,
             noise_std=0.5)
INTS = {"episodes", "time_steps", "memory_size", "batch_size"}
PAIRS = {"critic_layers", "actor_layers"}


@pytest.fixture(scope="module")
def space():
    return SearchSpace.load()


def _write(tmp_path, text, name="space.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


# ---------------------------------------------------------------- packaged space


def test_packaged_space_matches_the_spec_table(space):
    assert space.names == NAMES
    assert space.dims == 14
    np.testing.assert_array_equal(space.lower, np.zeros(14))
    np.testing.assert_array_equal(space.upper, np.ones(14))
    assert space.dim_names[8:12] == ["critic_layers[0]", "critic_layers[1]",
                                     "actor_layers[0]", "actor_layers[1]"]
    kinds = {p.name: p.kind for p in space.params}
    assert kinds["memory_size"] == "log-int" and kinds["critic_lr"] == "log"
    assert kinds["episodes"] == "int" and kinds["gamma"] == "float"
    assert SearchSpace.load(DEFAULT_SPACE_PATH).to_dict() == space.to_dict()


def test_decode_corners_give_exact_lows_and_highs(space):
    assert space.decode(np.zeros(14)) == LOWS
    assert space.decode(np.ones(14)) == HIGHS
    # outside the cube is clipped onto it
    assert space.decode(np.full(14, -3.0)) == LOWS
    assert space.decode(np.full(14, 7.0)) == HIGHS


def test_decode_middle_hand_computed(space):
    d = space.decode(np.full(14, 0.5))
    assert d["episodes"] == 100 + math.floor(0.5 * 901) == 550
    assert d["time_steps"] == 300  # 100 + floor(0.5 * 401)
    assert d["batch_size"] == 144  # 32 + floor(0.5 * 225)
    assert d["critic_layers"] == [68, 68] == d["actor_layers"]  # 8 + floor(60.5)
    assert d["exploration"] == pytest.approx(0.15, rel=1e-12)
    assert d["gamma"] == pytest.approx(0.9495, rel=1e-12)
    assert d["noise_std"] == pytest.approx(0.275, rel=1e-12)
    for k in ("critic_lr", "actor_lr", "tau"):
        assert d[k] == pytest.approx(1e-3, rel=1e-12)  # geometric middle
    # log-int: geometric middle of [9999.5, 100000.5], rounded
    assert d["memory_size"] == round(math.sqrt(9999.5 * 100000.5)) == 31622


def test_decoded_types(space):
    rng = np.random.default_rng(0)
    for d in space.decode_population(rng.random((25, 14))):
        assert list(d) == NAMES
        for k, v in d.items():
            if k in PAIRS:
                assert type(v) is list and len(v) == 2
                assert all(type(x) is int and 8 <= x <= 128 for x in v)
            elif k in INTS:
                assert type(v) is int and LOWS[k] <= v <= HIGHS[k]
            else:
                assert type(v) is float and LOWS[k] <= v <= HIGHS[k]


def test_pair_dimensions_decode_independently(space):
    u = np.zeros(14)
    u[9] = 1.0  # critic_layers[1]
    d = space.decode(u)
    assert d["critic_layers"] == [8, 128] and d["actor_layers"] == [8, 8]


def test_decode_rejects_bad_input(space):
    with pytest.raises(ValueError, match="14"):
        space.decode(np.zeros(13))
    with pytest.raises(ValueError, match="NaN"):
        space.decode(np.full(14, np.nan))
    with pytest.raises(ValueError, match="14"):
        space.decode_population(np.zeros((3, 12)))


# ---------------------------------------------------------------- integer bins


def test_int_bins_are_uniform(tmp_path):
    sp = SearchSpace.load(_write(tmp_path, """
[k]
kind = "int"
low = 3
high = 9

[pair]
kind = "int-pair"
low = 8
high = 128
"""))
    grid = np.linspace(0.0, 1.0, 7001)  # includes both ends
    counts = Counter(sp["k"].decode([u]) for u in grid)
    assert sorted(counts) == list(range(3, 10))
    assert max(counts.values()) - min(counts.values()) <= 1
    grid = np.linspace(0.0, 1.0, 121 * 50 + 1)
    counts = Counter(sp["pair"].decode([u, u])[0] for u in grid)
    assert sorted(counts) == list(range(8, 129))
    assert max(counts.values()) - min(counts.values()) <= 1


def test_log_int_bins_follow_log_widths(tmp_path):
    sp = SearchSpace.load(_write(tmp_path, """
[m]
kind = "log-int"
low = 1
high = 6
"""))
    n = 60001
    counts = Counter(sp["m"].decode([u]) for u in np.linspace(0.0, 1.0, n))
    assert sorted(counts) == [1, 2, 3, 4, 5, 6]
    total = math.log(6.5 / 0.5)
    for v in range(1, 7):
        expected = math.log((v + 0.5) / (v - 0.5)) / total
        assert abs(counts[v] / n - expected) < 2.0 / n * 10


# ---------------------------------------------------------------- encode


def test_encode_decode_round_trip(space):
    rng = np.random.default_rng(1)
    for u in rng.random((200, 14)):
        d = space.decode(u)
        back = space.decode(space.encode(d))
        for k in NAMES:
            if k in INTS or k in PAIRS:
                assert back[k] == d[k]
            else:
                assert back[k] == pytest.approx(d[k], rel=1e-12, abs=1e-15)
    # floats invert exactly up to rounding, ints land in their own bin
    u = rng.random(14)
    float_dims = [i for i, n in enumerate(space.dim_names)
                  if n.split("[")[0] not in INTS | PAIRS]
    np.testing.assert_allclose(space.encode(space.decode(u))[float_dims],
                               u[float_dims], rtol=1e-9)


def test_encode_places_paper_values_in_the_cube(space):
    # values quoted in the paper's text (892 episodes, 490 steps, exploration 0.15,
    # gamma 0.96, memory 13519, tau 0.006, noise 0.184) plus in-range others
    values = dict(episodes=892, time_steps=490, exploration=0.15, critic_lr=2e-3,
                  actor_lr=1e-3, gamma=0.96, memory_size=13519, tau=0.006,
                  critic_layers=[64, 32], actor_layers=[16, 100], batch_size=64,
                  noise_std=0.184, unrelated_key="ignored")
    u = space.encode(values)
    assert u.shape == (14,) and np.all((u >= 0) & (u <= 1))
    d = space.decode(u)
    for k in NAMES:
        assert d[k] == pytest.approx(values[k], rel=1e-12)
    assert space.encode(LOWS).min() >= 0 and space.encode(HIGHS).max() <= 1


def test_encode_errors_and_clip(space):
    good = dict(LOWS)
    del good["tau"]
    with pytest.raises(ValueError, match="tau"):
        space.encode(good)
    bad = dict(LOWS, batch_size=1000)
    with pytest.raises(ValueError, match="batch_size.*outside"):
        space.encode(bad)
    assert space.decode(space.encode(bad, clip=True))["batch_size"] == 256
    with pytest.raises(ValueError, match="critic_layers"):
        space.encode(dict(LOWS, critic_layers=[8, 8, 8]))
    with pytest.raises(ValueError, match="gamma"):
        space.encode(dict(LOWS, gamma="high"))


# ---------------------------------------------------------------- user files


def test_user_space_file_is_used(tmp_path):
    sp = SearchSpace.load(_write(tmp_path, """
# a smaller space
[lr]
kind = "log"
low = 1e-5
high = 1e-1
description = "learning rate"

[units]
kind = "int-pair"
low = 16.0
high = 64
"""))
    assert sp.names == ["lr", "units"] and sp.dims == 3
    assert sp.decode([0.5, 0.0, 1.0]) == {"lr": pytest.approx(1e-3), "units": [16, 64]}
    assert sp["units"].low == 16 and type(sp["units"].low) is int
    assert SearchSpace.from_dict(sp.to_dict()).to_dict() == sp.to_dict()


BAD_FILES = [
    ('[a]\nkind = "cubic"\nlow = 0\nhigh = 1\n', r"\[a\].*unknown kind 'cubic'"),
    ('[a]\nkind = "float"\nlow = 1\nhigh = 1\n', r"\[a\].*low < high"),
    ('[a]\nkind = "int"\nlow = 5\nhigh = 2\n', r"\[a\].*low < high"),
    ('[lr]\nkind = "log"\nlow = 0.0\nhigh = 1\n', r"\[lr\].*low > 0"),
    ('[lr]\nkind = "log"\nlow = -1\nhigh = 1\n', r"\[lr\].*low > 0"),
    ('[m]\nkind = "log-int"\nlow = 0\nhigh = 10\n', r"\[m\].*low >= 1"),
    ('[a]\nkind = "float"\nlow = 0\n', r"\[a\].*missing.*high"),
    ('[a]\nlow = 0\nhigh = 1\n', r"\[a\].*missing.*kind"),
    ('[a]\nkind = "float"\nlow = 0\nhigh = 1\nhihg = 2\n', r"\[a\].*unknown field.*hihg"),
    ('[a]\nkind = "int"\nlow = 0.5\nhigh = 4\n', r"\[a\].*integer low"),
    ('[a]\nkind = "float"\nlow = "zero"\nhigh = 1\n', r"\[a\].*low must be a number"),
    ('a = 3\n', r"\[a\].*must be a table"),
    ('# nothing here\n', r"no parameters"),
    ('[a\nkind = float\n', r"not valid TOML"),
]


@pytest.mark.parametrize("text, match", BAD_FILES)
def test_malformed_space_files_raise(tmp_path, text, match):
    path = _write(tmp_path, text, name="my_space.toml")
    with pytest.raises(ValueError, match=match) as err:
        SearchSpace.load(path)
    msg = str(err.value)
    assert "my_space.toml" in msg
    assert "\n" not in msg


def test_missing_space_file_raises(tmp_path):
    with pytest.raises(ValueError, match="nope.toml"):
        SearchSpace.load(tmp_path / "nope.toml")
