"""Hyperparameter search space: a validated TOML description and the unit-cube mapping.

This module's one job is to translate between the GWO's box [0, 1]^dims and
typed DDPG hyperparameters. The space is data (``space.toml`` beside this
file by default; a user may edit it or pass another file): one TOML table per
hyperparameter, in order, each with ``kind``, ``low`` and ``high`` (and an
optional free-text ``description``)::

    [critic_lr]
    kind = "log"
    low = 1e-4
    high = 1e-2

Kinds and how a unit value u (clipped to [0, 1]) decodes:

* ``float``    low + u (high - low)
* ``log``      exp(log low + u (log high - log low)); needs low > 0
* ``int``      n = high - low + 1 equal-width bins: low + min(floor(u n), n - 1),
               so every integer of [low, high] is equally likely under uniform u,
               u = 0 gives low and u = 1 gives high
* ``log-int``  the same on the log scale: x = exp(log(low - 1/2) + u (log(high + 1/2)
               - log(low - 1/2))), rounded half up and clipped to [low, high];
               each integer v gets the log-width of [v - 1/2, v + 1/2]; needs low >= 1
* ``int-pair`` two independent ``int`` dimensions with the same low/high
               (e.g. the two hidden-layer sizes); decodes to a list of 2 ints

For float kinds u = 0 and u = 1 give exactly low and high. ``encode`` is the
approximate inverse: floats invert the formula, integers map to the centre
of their bin (in u), so ``decode(encode(values))`` returns the same integers
and floats equal up to rounding.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["KINDS", "Param", "SearchSpace", "DEFAULT_SPACE_PATH"]

KINDS = ("float", "log", "int", "log-int", "int-pair")
_INT_KINDS = ("int", "log-int", "int-pair")
_ALLOWED_KEYS = {"kind", "low", "high", "description"}
DEFAULT_SPACE_PATH = Path(__file__).with_name("space.toml")


def _clip01(u: float) -> float:
    return 0.0 if u <= 0.0 else (1.0 if u >= 1.0 else u)


@dataclass(frozen=True)
class Param:
    """One hyperparameter: its name, kind, bounds (ints for integer kinds)."""

    name: str
    kind: str
    low: float | int
    high: float | int
    description: str = ""

    @property
    def width(self) -> int:
        """Number of unit-cube dimensions it takes (2 for ``int-pair``)."""
        return 2 if self.kind == "int-pair" else 1

    # -- one unit-cube coordinate <-> one scalar value -------------------

    def _decode_one(self, u: float) -> float | int:
        u = _clip01(u)
        lo, hi = self.low, self.high
        if self.kind == "float":
            if u == 0.0:
                return float(lo)
            if u == 1.0:
                return float(hi)
            return float(min(max(lo + u * (hi - lo), lo), hi))
        if self.kind == "log":
            if u == 0.0:
                return float(lo)
            if u == 1.0:
                return float(hi)
            v = math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
            return float(min(max(v, lo), hi))
        if self.kind in ("int", "int-pair"):
            n = hi - lo + 1
            return int(lo + min(int(math.floor(u * n)), n - 1))
        if self.kind == "log-int":
            l0, l1 = math.log(lo - 0.5), math.log(hi + 0.5)
            x = math.exp(l0 + u * (l1 - l0))
            return int(min(max(math.floor(x + 0.5), lo), hi))
        raise AssertionError(self.kind)  # validated at construction

    def _encode_one(self, v: Any, clip: bool) -> float:
        lo, hi = self.low, self.high
        if isinstance(v, (bool, np.bool_)) or not isinstance(
            v, (int, float, np.integer, np.floating)
        ):
            raise ValueError(f"[{self.name}] value must be a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"[{self.name}] value must be finite, got {v!r}")
        if v < lo or v > hi:
            if not clip:
                raise ValueError(
                    f"[{self.name}] value {v!r} is outside [{lo}, {hi}] "
                    "(pass clip=True to clip it)"
                )
            v = min(max(v, lo), hi)
        if self.kind == "float":
            return (v - lo) / (hi - lo)
        if self.kind == "log":
            return (math.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo))
        k = round(v)
        if self.kind in ("int", "int-pair"):
            return (k - lo + 0.5) / (hi - lo + 1)
        # log-int: centre (in u) of the bin that decodes to k
        l0, l1 = math.log(lo - 0.5), math.log(hi + 0.5)
        u_lo = (math.log(k - 0.5) - l0) / (l1 - l0)
        u_hi = (math.log(k + 0.5) - l0) / (l1 - l0)
        return 0.5 * (u_lo + u_hi)

    def decode(self, u: Sequence[float]) -> float | int | list[int]:
        """Value from this parameter's ``width`` unit coordinates."""
        if self.kind == "int-pair":
            return [self._decode_one(float(u[0])), self._decode_one(float(u[1]))]
        return self._decode_one(float(u[0]))

    def encode(self, value: Any, clip: bool = False) -> list[float]:
        """Unit coordinates (a list of ``width`` floats) for ``value``."""
        if self.kind == "int-pair":
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
                raise ValueError(
                    f"[{self.name}] an int-pair value must be 2 integers, got {value!r}"
                )
            return [self._encode_one(v, clip) for v in value]
        return [self._encode_one(value, clip)]


def _check_entry(name: str, entry: Any, source: str) -> Param:
    where = f"{source}: [{name}]"
    if not isinstance(entry, Mapping):
        raise ValueError(
            f"{where} must be a table with kind, low and high, got {entry!r}"
        )
    missing = [k for k in ("kind", "low", "high") if k not in entry]
    if missing:
        raise ValueError(f"{where} is missing the field(s) {', '.join(missing)}")
    extra = sorted(set(entry) - _ALLOWED_KEYS)
    if extra:
        raise ValueError(
            f"{where} has unknown field(s) {', '.join(extra)} "
            "(allowed: kind, low, high, description)"
        )
    kind = entry["kind"]
    if kind not in KINDS:
        raise ValueError(
            f"{where} has unknown kind {kind!r} (expected one of {', '.join(KINDS)})"
        )
    bounds = {}
    for key in ("low", "high"):
        v = entry[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{where} {key} must be a number, got {v!r}")
        if not math.isfinite(v):
            raise ValueError(f"{where} {key} must be finite, got {v!r}")
        if kind in _INT_KINDS:
            if isinstance(v, float) and not v.is_integer():
                raise ValueError(
                    f"{where} kind {kind!r} needs integer {key}, got {v!r}"
                )
            v = int(v)
        else:
            v = float(v)
        bounds[key] = v
    low, high = bounds["low"], bounds["high"]
    if not low < high:
        raise ValueError(f"{where} needs low < high, got low={low!r}, high={high!r}")
    if kind == "log" and low <= 0:
        raise ValueError(f"{where} kind 'log' needs low > 0, got low={low!r}")
    if kind == "log-int" and low < 1:
        raise ValueError(f"{where} kind 'log-int' needs low >= 1, got low={low!r}")
    desc = entry.get("description", "")
    if not isinstance(desc, str):
        raise ValueError(f"{where} description must be a string, got {desc!r}")
    return Param(name=name, kind=kind, low=low, high=high, description=desc)


class SearchSpace:
    """An ordered set of :class:`Param` and the unit cube [0, 1]^dims they span.

    Dimensions are laid out in file order; an ``int-pair`` takes two
    consecutive dimensions (see :attr:`dim_names`).
    """

    def __init__(self, params: Iterable[Param], source: str = "<memory>") -> None:
        self.params: tuple[Param, ...] = tuple(params)
        self.source = source
        if not self.params:
            raise ValueError(f"{source}: the search space defines no parameters")
        names = [p.name for p in self.params]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"{source}: parameter(s) defined twice: {', '.join(dup)}")
        self._slices: dict[str, slice] = {}
        start = 0
        for p in self.params:
            self._slices[p.name] = slice(start, start + p.width)
            start += p.width
        self._dims = start

    # -- construction -------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<dict>") -> SearchSpace:
        """Build from ``{name: {kind, low, high}}`` (the parsed TOML), validating it."""
        if not isinstance(data, Mapping):
            raise ValueError(f"{source}: a search space must be a table of tables")
        params = [_check_entry(str(name), entry, source) for name, entry in data.items()]
        return cls(params, source=source)

    @classmethod
    def load(cls, path: str | Path | None = None) -> SearchSpace:
        """Read and validate a space file (default: the packaged ``space.toml``)."""
        p = DEFAULT_SPACE_PATH if path is None else Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise ValueError(f"{p}: cannot read the search space file ({exc.strerror})") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{p}: not valid TOML ({exc})") from None
        return cls.from_dict(data, source=str(p))

    # -- shape --------------------------------------------------------------

    @property
    def names(self) -> list[str]:
        """Hyperparameter names, in order (the keys of ``decode``'s dict)."""
        return [p.name for p in self.params]

    @property
    def dims(self) -> int:
        """Number of unit-cube dimensions (an int-pair counts 2)."""
        return self._dims

    @property
    def dim_names(self) -> list[str]:
        """A label per dimension: ``name`` or ``name[0]``/``name[1]`` for pairs."""
        out = []
        for p in self.params:
            out += [f"{p.name}[{i}]" for i in range(2)] if p.width == 2 else [p.name]
        return out

    @property
    def dim_params(self) -> list[Param]:
        """The Param behind each dimension, in dimension order (an int-pair's twice)."""
        return [p for p in self.params for _ in range(p.width)]

    @property
    def lower(self) -> np.ndarray:
        """Lower corner of the cube (zeros)."""
        return np.zeros(self._dims)

    @property
    def upper(self) -> np.ndarray:
        """Upper corner of the cube (ones)."""
        return np.ones(self._dims)

    def __getitem__(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def __len__(self) -> int:
        return len(self.params)

    def __repr__(self) -> str:
        return f"SearchSpace({self.names!r}, dims={self.dims}, source={self.source!r})"

    # -- mapping ------------------------------------------------------------

    def decode(self, u: Any) -> dict[str, Any]:
        """Typed values (int, float or [int, int]) for one unit-cube point.

        ``u`` is clipped to [0, 1]; it must have ``dims`` finite entries.
        """
        try:
            x = np.asarray(u, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("decode() needs a vector of numbers") from None
        if x.shape != (self._dims,):
            raise ValueError(
                f"decode() needs a vector of {self._dims} numbers, got shape {x.shape}"
            )
        if np.isnan(x).any():
            raise ValueError("decode() got NaN in the unit-cube vector")
        x = np.clip(x, 0.0, 1.0)
        return {p.name: p.decode(x[self._slices[p.name]].tolist()) for p in self.params}

    def decode_population(self, X: Any) -> list[dict[str, Any]]:
        """``decode`` of every row of a (wolves x dims) array."""
        try:
            arr = np.asarray(X, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("decode_population() needs an array of numbers") from None
        if arr.ndim != 2 or arr.shape[1] != self._dims:
            raise ValueError(
                f"decode_population() needs shape (wolves, {self._dims}), got {arr.shape}"
            )
        return [self.decode(row) for row in arr]

    def encode(self, values: Mapping[str, Any], clip: bool = False) -> np.ndarray:
        """Unit-cube point for a dict of values (approximate inverse of ``decode``).

        Every name of the space must be present (extra keys are ignored).
        A value outside [low, high] raises ``ValueError`` unless ``clip``.
        """
        missing = [n for n in self.names if n not in values]
        if missing:
            raise ValueError(f"encode() is missing value(s) for {', '.join(missing)}")
        out = np.empty(self._dims)
        for p in self.params:
            out[self._slices[p.name]] = p.encode(values[p.name], clip=clip)
        return np.clip(out, 0.0, 1.0)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain-data copy of the space (for recording it beside a search's results)."""
        out: dict[str, dict[str, Any]] = {}
        for p in self.params:
            entry: dict[str, Any] = {"kind": p.kind, "low": p.low, "high": p.high}
            if p.description:
                entry["description"] = p.description
            out[p.name] = entry
        return out
