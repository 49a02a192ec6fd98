"""Fuzzy automated load alleviation system (paper section 3.3).

A sampled-data controller plug-in (:class:`boomdyn.sim.protocols.SampledController`): the boom
elevator (rudder) deflection rate follows from the nozzle load fz (fy) through a fuzzy
rule base: the larger the load, the faster the deflection; elevator negative when fz > 0, rudder
positive when fy > 0 (conventions.md). Zero-order Sugeno inference with triangular input sets and
singleton outputs. The rule base is data (``boomdyn/data/alas.toml``); the simulator runs the
controller every ``sample_time`` with zero-order hold and enforces the surfaces' rate and position
limits.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import MappingProxyType

import numpy as np

from boomdyn.base.errors import ConfigError
from boomdyn.base.jit import njit
from boomdyn.base.params import finite_float, read_toml

DEG = math.pi / 180.0


@dataclass(frozen=True)
class FuzzyRuleBase:
    """Membership functions and rules of one channel.

    sets : name -> (left foot, peak, right foot) on the normalized load x in [-1, 1]
    singletons : name -> output value (fraction of the maximum rate)
    rules : input set name -> output singleton name
    """

    sets: dict
    singletons: dict
    rules: dict

    def __post_init__(self):
        # the rules as one table (left foot, peak, right foot, output) a row, for _sugeno
        rows = [(*self.sets[k], self.singletons[v]) for k, v in self.rules.items()]
        object.__setattr__(self, "table", np.array(rows, dtype=float).reshape(-1, 4))

    def membership(self, name: str, x: float) -> float:
        """Degree of membership of x in input set ``name`` (triangular)."""
        a, b, c = self.sets[name]
        return _triangle(a, b, c, float(x))

    def infer(self, x: float) -> float:
        """Weighted-average output for the normalized input x (clipped to [-1, 1])."""
        return _sugeno(self.table, float(x))


@njit
def _triangle(a, b, c, x):
    """Triangular membership with feet a, c and peak b."""
    if x == b:
        return 1.0
    if x < b:
        return 0.0 if x <= a else (x - a) / (b - a)
    return 0.0 if x >= c else (c - x) / (c - b)


@njit
def _sugeno(table, x):
    """Zero-order Sugeno inference: the membership-weighted average of the rules' singleton
    outputs at x clipped to [-1, 1] (rows of ``table``: left foot, peak, right foot, output);
    0 where no set covers x."""
    x = min(1.0, max(-1.0, x))
    num = den = 0.0
    for i in range(table.shape[0]):
        mu = _triangle(table[i, 0], table[i, 1], table[i, 2], x)
        if mu > 0.0:
            num += mu * table[i, 3]
            den += mu
    return num / den if den > 0.0 else 0.0


@dataclass(frozen=True)
class FuzzyALAS:
    """The load alleviation controller: elevator rate from fz, rudder rate from fy.

    dt : sample time [s]; load_scale : input normalization [N]; max_rate : output scale [rad/s]
    """

    dt: float
    load_scale: float
    max_rate: float
    elevator: FuzzyRuleBase
    rudder: FuzzyRuleBase
    name: str = "alas"
    #: channels it drives (:class:`boomdyn.sim.protocols.SampledController`)
    commands = MappingProxyType({"boom_elevator": "rate", "boom_rudder": "rate"})

    @property
    def sample_time_s(self) -> float:
        """Sample time [s] (the rule base's ``sample_time_s``)."""
        return self.dt

    def reset(self) -> None:
        """No discrete state: the law is static (a rate from the current loads)."""

    def update(self, m) -> dict:
        """Sampled-controller protocol: rates [rad/s] from the measured nozzle loads."""
        fy, fz = m.nozzle_load_B[1], m.nozzle_load_B[2]
        re, rr = self.rates(m.t, fy, fz, m.surfaces["boom_elevator"], m.surfaces["boom_rudder"])
        return {"boom_elevator": re, "boom_rudder": rr}

    def rates(self, t, fy, fz, elevator, rudder):
        """(elevator rate, rudder rate) [rad/s] for nozzle loads fy, fz [N]."""
        return (
            self.max_rate * self.elevator.infer(fz / self.load_scale),
            self.max_rate * self.rudder.infer(fy / self.load_scale),
        )


#: key -> (lowest, highest, unit, reason): the physical range of each scalar of the rule base file
RANGES = {
    "sample_time_s": (
        1e-3,
        1.0,
        "s",
        "flight-control computers run at 50-100 Hz; below 1 ms the run time is unbounded, above "
        "1 s the ALAS cannot act on the 1-2 s load transients",
    ),
    "load_scale_N": (
        1.0,
        1e6,
        "N",
        "the nozzle loads the ALAS alleviates are 0.1-10 kN; 1 MN is beyond any boom's strength",
    ),
    "max_rate_deg_s": (
        1e-3,
        300.0,
        "deg/s",
        "at most the surfaces' rate limits (checked against them too)",
    ),
}
FuzzyALAS.__doc__ += "\n    Ranges of the file's scalars: " + "; ".join(
    f"{k} [{lo:g}, {hi:g}] {unit} ({why})" for k, (lo, hi, unit, why) in RANGES.items()
)
#: most input sets and output singletons per file (the paper uses 7 of each)
MAX_SETS = 64
#: input set feet beyond this have no effect (the normalized load is clipped to [-1, 1])
SET_BOUND = 2.0


def default_alas_path() -> Path:
    return Path(str(resources.files("boomdyn.data").joinpath("alas.toml")))


def _check_law(src: str, ch: str, sets: dict, singles: dict, rules: dict) -> None:
    """The paper's law (section 3.3) with the conventions' signs: the rate opposes fz (elevator)
    or follows fy (rudder), is zero for the set centred on zero load, and grows in magnitude with
    the load: ordered by their peaks, the sets' outputs are monotone."""
    sign = -1.0 if ch == "elevator" else 1.0
    order = sorted(rules, key=lambda k: sets[k][1])
    for k in order:
        peak, out = sets[k][1], singles[rules[k]]
        if (peak == 0.0 and out != 0.0) or out * peak * sign < 0.0:
            want = "zero" if peak == 0.0 else ("<= 0" if peak * sign < 0 else ">= 0")
            raise ConfigError(
                src,
                f"rules.{ch}.{k}",
                f"output {rules[k]!r} = {out:g} for a set peaking at {peak:g}: "
                f"must be {want} (conventions.md: elevator rate opposes fz, "
                "rudder rate follows fy)",
            )
    for lo, hi in zip(order, order[1:], strict=False):
        if sign * (singles[rules[hi]] - singles[rules[lo]]) < 0.0:
            raise ConfigError(
                src,
                f"rules.{ch}.{hi}",
                f"output {rules[hi]!r} breaks the monotone law after set {lo!r} "
                "(the larger the load, the faster the deflection)",
            )


def load_alas(path=None, rate_limits=None) -> FuzzyALAS:
    """Load and validate a rule base file; ``rate_limits`` (elevator, rudder) [rad/s] bound the
    output scale."""
    p = Path(path) if path is not None else default_alas_path()
    return alas_from_dict(read_toml(p), str(p), rate_limits)


def alas_from_dict(d: dict, src: str, rate_limits=None) -> FuzzyALAS:
    """Validate a rule base given as a dict (the TOML file's keys); ``src`` names it in errors."""
    known = {"sample_time_s", "load_scale_N", "max_rate_deg_s", "sets", "singletons", "rules"}
    for k in d:
        if k not in known:
            hint = difflib.get_close_matches(k, sorted(known), n=1)
            tail = f"did you mean '{hint[0]}'?" if hint else f"known: {', '.join(sorted(known))}"
            raise ConfigError(src, k, f"unknown key ({tail})")
    for k in known:
        if k not in d:
            raise ConfigError(src, k, "missing required value")

    def pos(key):
        v = d[key]
        lo, hi, unit, why = RANGES[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or finite_float(v) is None:
            raise ConfigError(src, key, f"must be a finite number [{unit}], got {v!r}")
        if not lo <= v <= hi:
            raise ConfigError(src, key, f"must be in [{lo:g}, {hi:g}] {unit}, got {v!r} ({why})")
        return float(v)

    dt, scale, rate = pos("sample_time_s"), pos("load_scale_N"), pos("max_rate_deg_s") * DEG
    if rate_limits is not None and rate > min(rate_limits) * (1 + 1e-12):
        raise ConfigError(
            src,
            "max_rate_deg_s",
            f"exceeds the surface rate limit {min(rate_limits) / DEG:g} deg/s",
        )
    for k in ("sets", "singletons", "rules"):
        if not isinstance(d[k], dict) or not d[k]:
            raise ConfigError(src, k, "expected a table")
        if k != "rules" and len(d[k]) > MAX_SETS:
            raise ConfigError(src, k, f"{len(d[k])} entries; at most {MAX_SETS}")
    sets = {}
    for name, tri in d["sets"].items():
        if (
            not isinstance(tri, list)
            or len(tri) != 3
            or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in tri)
            or not all(-SET_BOUND <= x <= SET_BOUND for x in tri)
        ):
            raise ConfigError(
                src,
                f"sets.{name}",
                f"expected [left, peak, right] numbers in [-{SET_BOUND:g}, {SET_BOUND:g}] (the "
                f"normalized load is clipped to [-1, 1]), got {tri!r}",
            )
        a, b, c = (float(x) for x in tri)
        if not (a <= b <= c) or a == c:
            raise ConfigError(src, f"sets.{name}", "needs left <= peak <= right, left < right")
        sets[name] = (a, b, c)
    gaps = [
        x / 1000.0
        for x in range(-1000, 1001)
        if not any(a < x / 1000.0 < c or x / 1000.0 == b for a, b, c in sets.values())
    ]
    if gaps:
        raise ConfigError(
            src,
            "sets",
            f"no input set covers x = {gaps[0]:g} (the sets must "
            "cover the normalized load -1 ... 1)",
        )
    singles = {}
    for name, v in d["singletons"].items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not -1.0 <= v <= 1.0:
            raise ConfigError(src, f"singletons.{name}", "must be a number in [-1, 1]")
        singles[name] = float(v)
    chans = {}
    for ch in ("elevator", "rudder"):
        rules = d["rules"].get(ch)
        if not isinstance(rules, dict):
            raise ConfigError(src, f"rules.{ch}", "missing rule table")
        for k, v in rules.items():
            if k not in sets:
                raise ConfigError(src, f"rules.{ch}.{k}", "not a defined input set")
            if not isinstance(v, str) or v not in singles:
                raise ConfigError(src, f"rules.{ch}.{k}", f"output {v!r} is not a singleton")
        for k in sets:
            if k not in rules:
                raise ConfigError(
                    src,
                    f"rules.{ch}",
                    f"no rule for input set {k!r} (a load there would get no command)",
                )
        _check_law(src, ch, sets, singles, rules)
        chans[ch] = FuzzyRuleBase(sets=sets, singletons=singles, rules=dict(rules))
    extra = set(d["rules"]) - {"elevator", "rudder"}
    if extra:
        raise ConfigError(src, f"rules.{sorted(extra)[0]}", "unknown channel")
    return FuzzyALAS(
        dt=dt, load_scale=scale, max_rate=rate, elevator=chans["elevator"], rudder=chans["rudder"]
    )
