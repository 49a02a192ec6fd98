"""``boomdyn gusts``: the turbulence at the receiver's centre of mass, as a CSV a user can plot.

The air is the same frozen field the simulator samples (:class:`boomdyn.sim.wind_turbulence.
TurbulenceWind`): the record at X = x_R + V t, x_R the receiver's centre of mass in S_T (pivot
position from the URDF plus ``[receiver_position]``). Columns ``t_s, u_m_s, v_m_s, w_m_s`` (S_T,
added to the free stream (-V, 0, 0)).

The environment of a scenario case (keys of a ``[[cases]]`` table, defaults here)::

    turbulence = "none"              # "none" | "light" | "moderate" | "severe", or sigma [m/s]
    turbulence_seed = 0              # 0 ... 2^32 - 1: the same seed, the same air
    turbulence_model = "dryden"      # "dryden" | "von_karman"
    gust_amplitude_m_s = 0.0         # 1-cosine gust amplitude v_m [m/s], |v_m| <= 30; 0: none
    gust_length_m = 50.0             # its ramp length d_m [m], 1 ... 2000 (full gust: 2 d_m)
    gust_direction_T = [0, 0, 1]     # its direction in S_T (normalised; +z down)
    gust_start_s = 1.0               # when its front reaches the receiver's CG [s], 0 ... 3600
    gust_shape = "full"              # "full" (up and down over 2 d_m) | "ramp" (to v_m and hold)
    wake = false                     # the tanker's wake (modified horseshoe vortex)
"""

from __future__ import annotations

import argparse
import math
import os
import signal
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aero import turbulence as tb
from boomdyn.base.args import check_output_file, terminate_as_exit, whole_number
from boomdyn.base.errors import ConfigError
from boomdyn.base.io import atomic_writer

MAX_DURATION_S = 7200.0  #: longest record [s] (a 2 h record at Mach 0.95 is ~2.3e6 knots)
MAX_ROWS = 2_000_000  #: largest CSV [rows]
SEED_MAX = 2**32 - 1


def _bounded(lo: float, hi: float, lo_open: bool = False):
    """argparse type: a finite number in [lo, hi] ((lo, hi] if ``lo_open``)."""

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            x = math.nan
        ok = math.isfinite(x) and (x > lo if lo_open else x >= lo) and x <= hi
        if not ok:
            br = "(" if lo_open else "["
            raise argparse.ArgumentTypeError(
                f"expected a number in {br}{lo:g}, {hi:g}], got {text!r}"
            )
        return x

    return parse


def register_gusts(sub, add_common):
    p = sub.add_parser("gusts", help="write the turbulence at the receiver's CG as CSV")
    p.add_argument(
        "--level", choices=tuple(tb.LEVELS), required=True, help="MIL-F-8785C level (no default)"
    )
    p.add_argument(
        "--seed",
        type=whole_number(0, SEED_MAX),
        required=True,
        help="seed of the air [-] (no default: the same seed gives the same air)",
    )
    p.add_argument(
        "--duration-s",
        type=_bounded(0.0, MAX_DURATION_S, True),
        required=True,
        help=f"length of the record [s], at most {MAX_DURATION_S:g} (no default)",
    )
    p.add_argument("--out", metavar="FILE", required=True, help="CSV to write (no default)")
    p.add_argument(
        "--model", choices=tb.MODELS, default="dryden", help="spectrum form (default: dryden)"
    )
    p.add_argument(
        "--sigma-m-s",
        type=_bounded(0.0, 30.0),
        help="explicit intensity [m/s], 0 ... 30 (default: the level's table value)",
    )
    p.add_argument(
        "--dt-s", type=_bounded(1e-3, 1.0), default=0.01, help="output step [s] (default: 0.01)"
    )
    p.add_argument("--altitude-m", type=float, help="altitude [m] (default: the parameter file's)")
    p.add_argument("--mach", type=float, help="Mach number [-] (default: the parameter file's)")
    add_common(p)
    p.set_defaults(func=cmd_gusts)


def _condition(args):
    """(altitude [m], V [m/s], receiver CG in S_T [m], span [m]) from the configuration and the
    command line, validated like the configuration file."""
    from dataclasses import replace

    from aero.atmosphere import isa
    from boomdyn.base.params import FlightCondition, build_dataclass
    from boomdyn.sim.system import System

    system = System.build(args.config, args.urdf, aero=False)
    f = system.config.flight
    flight = build_dataclass(
        FlightCondition,
        dict(
            altitude_m=f.altitude if args.altitude_m is None else args.altitude_m,
            mach=f.mach if args.mach is None else args.mach,
        ),
        "<command line>",
        "flight.",
    )
    cfg = replace(system.config, flight=flight)
    rp = cfg.receiver_position
    p_R = np.asarray(system.model.geometry.p_TP_T, float) + (rp.x, rp.y, rp.z)
    V = flight.mach * isa(flight.altitude).a
    return flight.altitude, V, p_R, cfg.receiver_aero.b


def cmd_gusts(args) -> int:
    n = int(math.floor(args.duration_s / args.dt_s + 1e-9)) + 1
    if n > MAX_ROWS:
        raise ConfigError(
            "<command line>", "--dt-s", f"{n} rows > {MAX_ROWS}: use a longer step or a shorter run"
        )
    check_output_file(args.out, "--out")
    out = Path(args.out)
    signal.signal(signal.SIGTERM, terminate_as_exit)
    from boomdyn.sim.wind_turbulence import TurbulenceWind

    altitude, V, p_R, span = _condition(args)
    src = TurbulenceWind.build(
        args.level,
        args.seed,
        args.duration_s,
        altitude,
        V,
        span,
        args.model,
        args.sigma_m_s,
        x_min=float(p_R[0]),
    )
    src.y_ref = float(p_R[1])
    t = np.arange(n) * args.dt_s
    Path(os.path.abspath(out)).parent.mkdir(parents=True, exist_ok=True)  # probed above
    import csv  # here: the records writer alone uses it (~1 ms of every run's imports)

    with atomic_writer(out) as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(("t_s", "u_m_s", "v_m_s", "w_m_s"))
        for k0 in range(0, n, 65536):  # in blocks: bounded memory for long records
            tk = t[k0 : k0 + 65536]
            g = src.field.sample(p_R[0] + V * tk)
            for k in range(tk.size):
                w.writerow([f"{x:.12g}" for x in (tk[k], g[k, 0], g[k, 1], g[k, 2])])
    p = src.field.params
    print(
        f"wrote {out} ({n} rows): {args.level} {p.model}, sigma_u,v,w = {p.sigma_u:.3f}, "
        f"{p.sigma_v:.3f}, {p.sigma_w:.3f} m/s, L_u,w = {p.L_u:.1f}, {p.L_w:.1f} m, V = {V:.1f} m/s"
    )
    return 0


ENV_DEFAULTS = dict(
    turbulence="none",
    turbulence_seed=0,
    turbulence_model="dryden",
    gust_amplitude_m_s=0.0,
    gust_length_m=50.0,
    gust_direction_T=[0.0, 0.0, 1.0],
    gust_start_s=1.0,
    gust_shape="full",
    wake=False,
)
TURBULENCE = ("none", *tb.LEVELS)
SIGMA_MAX = 30.0  #: largest explicit turbulence intensity [m/s]


@dataclass(frozen=True)
class Environment:
    """The air of one case: turbulence (level or explicit sigma [m/s], seed, model), one
    1-cosine gust (amplitude [m/s], ramp length [m], direction in S_T, start [s], shape) and the
    tanker's wake (on/off). The default is still air."""

    turbulence: str = "none"
    turbulence_sigma: float | None = None
    turbulence_seed: int = 0
    turbulence_model: str = "dryden"
    gust_amplitude: float = 0.0
    gust_length: float = 50.0
    gust_direction_T: tuple = (0.0, 0.0, 1.0)
    gust_start: float = 1.0
    gust_shape: str = "full"
    wake: bool = False

    @property
    def still(self) -> bool:
        """True when no source is on (the run is exactly the still-air one)."""
        return self.turbulence == "none" and self.gust_amplitude == 0.0 and not self.wake


def _choice(src, key, v, allowed):
    if v not in allowed:
        raise ConfigError(src, key, f"must be one of {', '.join(map(str, allowed))}, got {v!r}")
    return v


def _num(src, key, v, lo, hi):
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConfigError(src, key, f"expected a finite number, got {v!r}")
    if not (lo <= v <= hi):
        raise ConfigError(src, key, f"must be within {lo:g} ... {hi:g}, got {v!r}")
    return float(v)


def _turbulence(src, key, v):
    """(level, explicit sigma or None) from a level name or a number [m/s]."""
    if isinstance(v, str):
        return _choice(src, key, v, TURBULENCE), None
    sigma = _num(src, key, v, 0.0, SIGMA_MAX)
    return ("moderate" if sigma > 0 else "none"), (sigma if sigma > 0 else None)


def parse_environment(c: dict, src: str, where: str) -> Environment:
    """The :class:`Environment` of a case table ``c`` (only the keys of ENV_DEFAULTS are read;
    the caller rejects unknown keys). One-line ConfigError naming ``src`` and the key."""
    v = {**ENV_DEFAULTS, **{k: c[k] for k in ENV_DEFAULTS if k in c}}
    level, sigma = _turbulence(src, f"{where}.turbulence", v["turbulence"])
    seed = v["turbulence_seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or not (0 <= seed <= SEED_MAX):
        raise ConfigError(
            src,
            f"{where}.turbulence_seed",
            f"expected a whole number 0 ... {SEED_MAX}, got {seed!r}",
        )
    d = v["gust_direction_T"]
    key = f"{where}.gust_direction_T"
    if not isinstance(d, list) or len(d) != 3:
        raise ConfigError(src, key, f"expected a list of 3 numbers (S_T x, y, z), got {d!r}")
    d = tuple(_num(src, f"{key}[{i}]", x, -1e3, 1e3) for i, x in enumerate(d))
    if math.hypot(*d) < 1e-9:
        raise ConfigError(src, key, "must not be the zero vector")
    if not isinstance(v["wake"], bool):
        raise ConfigError(src, f"{where}.wake", f"expected true or false, got {v['wake']!r}")
    return Environment(
        turbulence=level,
        turbulence_sigma=sigma,
        turbulence_seed=seed,
        turbulence_model=_choice(
            src, f"{where}.turbulence_model", v["turbulence_model"], tb.MODELS
        ),
        gust_amplitude=_num(src, f"{where}.gust_amplitude_m_s", v["gust_amplitude_m_s"], -30, 30),
        gust_length=_num(src, f"{where}.gust_length_m", v["gust_length_m"], 1.0, 2000.0),
        gust_direction_T=tuple(x / math.hypot(*d) for x in d),
        gust_start=_num(src, f"{where}.gust_start_s", v["gust_start_s"], 0.0, 3600.0),
        gust_shape=_choice(src, f"{where}.gust_shape", v["gust_shape"], ("full", "ramp")),
        wake=v["wake"],
    )


def wake_source(system):
    """The tanker's wake at the system's flight condition (a WindSource)."""
    from boomdyn.sim.wind_wake import WakeWind

    return WakeWind.build(system.aero.rho, system.aero.speed)


def environment_sources(env: Environment, system, horizon_s: float) -> list:
    """The wind sources of ``env`` for a run of ``horizon_s`` [s] of ``system`` (empty: still
    air). The turbulence record covers the run; the gust's front reaches the receiver's CG at
    ``gust_start``; the rolling gust is referred to the receiver's trim station."""
    if env.still:  # nothing to build (and the wind modules not imported)
        return []
    from boomdyn.sim.wind_gust import GustWind
    from boomdyn.sim.wind_turbulence import TurbulenceWind

    cfg, aero = system.config, system.aero
    rp = cfg.receiver_position
    p_R = np.asarray(system.model.geometry.p_TP_T, float) + (rp.x, rp.y, rp.z)
    out = []
    if env.turbulence != "none":
        src = TurbulenceWind.build(
            env.turbulence,
            env.turbulence_seed,
            horizon_s,
            cfg.flight.altitude,
            aero.speed,
            cfg.receiver_aero.b,
            env.turbulence_model,
            env.turbulence_sigma,
            x_min=float(p_R[0]) - 50.0,
        )
        src.y_ref = float(p_R[1])
        out.append(src)
    if env.gust_amplitude != 0.0:
        out.append(
            GustWind.reaching(
                float(p_R[0]),
                env.gust_start,
                aero.speed,
                amplitude=env.gust_amplitude,
                length=env.gust_length,
                direction_T=env.gust_direction_T,
                shape=env.gust_shape,
            )
        )
    if env.wake:
        out.append(wake_source(system))
    return out


def environment_summary(env: Environment) -> dict:
    """The environment's entry of a case in summary.json; empty in still air (so that still-air
    summaries keep their bytes)."""
    if env.still:
        return {}
    d = dict(turbulence=env.turbulence, wake=env.wake)
    if env.turbulence != "none":
        d.update(turbulence_seed=env.turbulence_seed, turbulence_model=env.turbulence_model)
        if env.turbulence_sigma is not None:
            d["turbulence_sigma_m_s"] = env.turbulence_sigma
    if env.gust_amplitude != 0.0:
        d.update(
            gust_amplitude_m_s=env.gust_amplitude,
            gust_length_m=env.gust_length,
            gust_start_s=env.gust_start,
            gust_shape=env.gust_shape,
            gust_direction_T=list(env.gust_direction_T),
        )
    return {"environment": d}


def environment_label(env: Environment) -> str:
    """A short description of the air of a case (for tables)."""
    parts = []
    if env.turbulence != "none":
        sig = f" sigma {env.turbulence_sigma:g} m/s" if env.turbulence_sigma is not None else ""
        parts.append(f"{env.turbulence}{sig} ({env.turbulence_model}, seed {env.turbulence_seed})")
    if env.gust_amplitude != 0.0:
        parts.append(f"1-cos gust {env.gust_amplitude:g} m/s over {2 * env.gust_length:g} m")
    if env.wake:
        parts.append("wake")
    return ", ".join(parts) or "still air"


def summary_table(title: str, rows: list, cases: list) -> str:
    """Markdown table of the peak and RMS nozzle loads [N] of a scenario's cases (``rows``: the
    summary.json entries, ``cases``: the cases in the same order)."""
    head = (
        f"# {title}\n\n"
        "| case | air | ALAS | status | peak fx | peak fy | peak fz | RMS fx | RMS fy | RMS fz |\n"
        "|---|---|---|---|---:|---:|---:|---:|---:|---:|\n"
    )
    lines = []
    for r, c in zip(rows, cases, strict=True):
        nums = [r[f"peak_abs_f{k}_N"] for k in "xyz"] + [r[f"rms_f{k}_N"] for k in "xyz"]
        status = r["status"] + ("" if r["status"] == "completed" else f" at {r['t_end_s']:.2f} s")
        lines.append(
            f"| {c.name} | {environment_label(c.environment)} | {'on' if c.alas else 'off'} | "
            f"{status} | " + " | ".join(f"{x:.0f}" for x in nums) + " |"
        )
    return head + "\n".join(lines) + "\n\nLoads in N (nozzle loads in S_B, paper Eq. 18).\n"
