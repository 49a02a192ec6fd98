"""Atmospheric turbulence of MIL-F-8785C (section 3.7) / MIL-HDBK-1797: Dryden and von Karman
spectra, intensities and scale lengths by altitude, and a seeded frozen field.

Spectra (one-sided, in spatial frequency Omega [rad/m]; variance = integral over 0 ... inf):

- Dryden (MIL-F-8785C Table/Eq. for the "Dryden form", 3.7.2.2)::

    Phi_u(O) = sigma_u^2 (2 L_u / pi) / (1 + (L_u O)^2)
    Phi_v(O) = sigma_v^2 (L_v / pi) (1 + 3 (L_v O)^2) / (1 + (L_v O)^2)^2      (w: same form)

- von Karman (MIL-F-8785C 3.7.2.1), a = 1.339::

    Phi_u(O) = sigma_u^2 (2 L_u / pi) / (1 + (a L_u O)^2)^(5/6)
    Phi_v(O) = sigma_v^2 (L_v / pi) (1 + 8/3 (a L_v O)^2) / (1 + (a L_v O)^2)^(11/6)

- rotational gusts (MIL-F-8785C 3.7.2.3, b the wing span)::

    Phi_p(O) = (sigma_w^2 / L_w) 0.8 (pi L_w / (4 b))^(1/3) / (1 + (4 b O / pi)^2)
    q_g = -d w_g / d x  and  r_g = d v_g / d x, each through the lag 1 / (1 + (4 b / pi) i O)
    (3 b / pi for r_g), i.e. Phi_q = O^2 / (1 + (4 b O / pi)^2) Phi_w.

  Signs: p_g, q_g, r_g are the rates of the rigid rotation equivalent to the gust gradients, so
  that the air-relative body rates are omega - omega_g (Etkin, "Dynamics of Atmospheric Flight",
  ch. 13; boomdyn.sim.environment). Texts quoting the standard differ in the signs of q_g and r_g;
  the spectra do not depend on them.

Variance below O = 1/L (derived from the Dryden forms, x = L O; used by the tests):
u: (2/pi) atan(1) = 1/2; v, w: (1/pi) int_0^1 (1 + 3 x^2)/(1 + x^2)^2 dx = (1/pi)(pi/2 - 1/2)
= 1/2 - 1/(2 pi) ~ 0.3408 (the integrand is 3/(1 + x^2) - 2/(1 + x^2)^2).

Intensities: above 2000 ft the probability-of-exceedance table (MIL-F-8785C Figure 7, as carried in
JSBSim's ``FGWinds``), sigma_u = sigma_v = sigma_w; L_u = L_v = L_w = 1750 ft (Dryden) or 2500 ft
(von Karman). Below 1000 ft the low-altitude law (3.7.2.2): L_w = h, L_u = L_v = h / (0.177 +
0.000823 h)^1.2, sigma_w = 0.1 W_20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4 (h in
ft), with W_20 = 15, 30, 45 kt for light, moderate, severe. In between, sigma and L are
interpolated linearly in altitude between their 1000 ft and 2000 ft values (as MATLAB's Dryden
block does).

Frozen field (Taylor's hypothesis). JSBSim and MATLAB filter white noise at every integration step,
which ties the gust to the step and makes every point of the aircraft see an independent gust.
Here the air is a fixed, smooth function of the along-track air coordinate X [m] (a point p of S_T
at time t sits at X = p_x + V t): a periodic Gaussian record synthesised in the Fourier domain
(independent normal coefficients scaled by sqrt(Phi dO), seeded), band-limited at a cutoff
wavelength (default 10 m: shorter gusts are outside quasi-steady aerodynamics, Sears' reduced
frequency pi c / lambda > 1 for the receiver's 3.45 m chord, and hold ~0.3 % of the variance), and
represented by the periodic quintic B-spline that interpolates it (C4 in X; evaluating it costs
six coefficients per point, whatever the record length). Same seed, same air; results do not depend
on the integrator's steps; the boom strips and the receiver see one field shifted by their
separation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from boomdyn.base.jit import njit

FT = 0.3048  #: [m per ft]
KT = 0.514444  #: [m/s per knot]
LEVELS = {"light": 1e-2, "moderate": 1e-3, "severe": 1e-5}  #: level -> probability of exceedance
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}  #: wind at 20 ft, low-altitude law [kt]
MODELS = ("dryden", "von_karman")
VK_A = 1.339  #: von Karman's constant of MIL-F-8785C [-]
#: altitude columns of the probability-of-exceedance table [ft]
POE_ALT_FT = (500, 1750, 3750, 7500, 15000, 25000, 35000, 45000, 55000, 65000, 75000, 80000)
#: sigma [ft/s] by probability of exceedance (MIL-F-8785C Figure 7; JSBSim FGWinds)
POE_SIGMA_FT_S = {
    2e-1: (3.2, 2.2, 1.5, 0, 0, 0, 0, 0, 0, 0, 0, 0),
    1e-1: (4.2, 3.6, 3.3, 1.6, 0, 0, 0, 0, 0, 0, 0, 0),
    1e-2: (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0, 0, 0, 0, 0),
    1e-3: (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0, 0, 0),
    1e-4: (11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1),
    1e-5: (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
    1e-6: (18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2),
}
#: components of a frozen field record, in this order
COMPONENTS = ("u", "v", "w", "p", "q", "r")


@dataclass(frozen=True)
class TurbulenceParameters:
    """Intensities [m/s] and scale lengths [m] of the three gust components, model name."""

    sigma_u: float
    sigma_v: float
    sigma_w: float
    L_u: float
    L_v: float
    L_w: float
    model: str = "dryden"


def _check_level(level):
    if level not in LEVELS:
        raise ValueError(f"turbulence level {level!r}: expected one of {', '.join(LEVELS)}")


def high_altitude_sigma(level: str, altitude_m: float) -> float:
    """sigma [m/s] from the probability-of-exceedance table at ``altitude_m`` [m], linear in
    altitude between the columns (held at the 500 ft value below 500 ft)."""
    _check_level(level)
    h_ft = altitude_m / FT
    if not (0.0 <= h_ft <= POE_ALT_FT[-1]):
        raise ValueError(f"altitude {altitude_m!r} m outside the table (0 ... 80000 ft)")
    return float(np.interp(h_ft, POE_ALT_FT, POE_SIGMA_FT_S[LEVELS[level]])) * FT


def _low_altitude(level, h_ft):
    """(sigma_u = sigma_v, sigma_w [m/s], L_u = L_v, L_w [m]) of the low-altitude law."""
    h = max(h_ft, 10.0)  # the law is stated down to 10 ft
    k = 0.177 + 0.000823 * h
    sw = 0.1 * W20_KT[level] * KT
    return sw / k**0.4, sw, h / k**1.2 * FT, h * FT


def turbulence_parameters(
    level: str, altitude_m: float, model: str = "dryden", sigma_m_s: float | None = None
) -> TurbulenceParameters:
    """MIL-F-8785C intensities and scale lengths at ``altitude_m`` [m] for ``level``; an explicit
    ``sigma_m_s`` [m/s] replaces all three intensities (the scale lengths stay)."""
    _check_level(level)
    if model not in MODELS:
        raise ValueError(f"turbulence model {model!r}: expected one of {', '.join(MODELS)}")
    h_ft = altitude_m / FT
    L_hi = (1750.0 if model == "dryden" else 2500.0) * FT
    if h_ft >= 2000.0:
        s = high_altitude_sigma(level, altitude_m)
        su = sw = s
        Lu = Lw = L_hi
    else:
        su, sw, Lu, Lw = _low_altitude(level, min(h_ft, 1000.0))
        if h_ft > 1000.0:  # linear between the 1000 ft law and the 2000 ft table
            f = (h_ft - 1000.0) / 1000.0
            s2 = high_altitude_sigma(level, 2000.0 * FT)
            su, sw = su + f * (s2 - su), sw + f * (s2 - sw)
            Lu, Lw = Lu + f * (L_hi - Lu), Lw + f * (L_hi - Lw)
    if sigma_m_s is not None:
        if not (sigma_m_s >= 0.0 and math.isfinite(sigma_m_s)):
            raise ValueError(f"sigma {sigma_m_s!r} m/s: expected a finite number >= 0")
        su = sw = float(sigma_m_s)
    return TurbulenceParameters(su, su, sw, Lu, Lu, Lw, model)


def spectrum(component: str, Omega, sigma: float, L: float, model: str = "dryden"):
    """One-sided spectrum Phi(Omega) [m^2/s^2 per rad/m] of ``component`` "u", "v" or "w" at
    spatial frequency ``Omega`` [rad/m] (MIL-F-8785C forms, module docstring)."""
    O = np.asarray(Omega, float)
    if model == "dryden":
        x2 = (L * O) ** 2
        if component == "u":
            return sigma**2 * (2.0 * L / math.pi) / (1.0 + x2)
        return sigma**2 * (L / math.pi) * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2
    x2 = (VK_A * L * O) ** 2
    if component == "u":
        return sigma**2 * (2.0 * L / math.pi) / (1.0 + x2) ** (5.0 / 6.0)
    return sigma**2 * (L / math.pi) * (1.0 + 8.0 / 3.0 * x2) / (1.0 + x2) ** (11.0 / 6.0)


def roll_spectrum(Omega, sigma_w: float, L_w: float, span: float):
    """Phi_p(Omega) [rad^2/s^2 per rad/m] of the rolling gust p_g (MIL-F-8785C 3.7.2.3), for a
    wing of span ``span`` [m]."""
    O = np.asarray(Omega, float)
    k = 0.8 * (math.pi * L_w / (4.0 * span)) ** (1.0 / 3.0)
    return sigma_w**2 / L_w * k / (1.0 + (4.0 * span * O / math.pi) ** 2)


def quintic_symbol(theta):
    """DFT of the quintic B-spline at the integers, (66 + 52 cos th + 2 cos 2 th)/120 [-]."""
    return (66.0 + 52.0 * np.cos(theta) + 2.0 * np.cos(2.0 * theta)) / 120.0


@dataclass(frozen=True)
class FrozenField:
    """A frozen turbulence record: periodic quintic B-splines in the air coordinate X [m].

    ``coef`` (6, n): spline coefficients of u, v, w [m/s] and p_g, q_g, r_g [rad/s] on knots
    X = x0 + j dx, j = 0 ... n-1, period n dx [m]; (4, n) without q_g and r_g (a record made
    with ``rates=False``). Build with :func:`frozen_field`.
    """

    params: TurbulenceParameters
    seed: int
    span: float  #: wing span the rotational gusts are filtered for [m]
    x0: float  #: first knot [m]
    dx: float  #: knot spacing [m]
    coef: np.ndarray
    cutoff_wavelength: float  #: shortest gust kept [m]

    @property
    def period(self) -> float:
        """Length of the record before it repeats [m]."""
        return self.coef.shape[1] * self.dx

    def sample(self, X) -> np.ndarray:
        """(len(X), 6): u, v, w [m/s], p_g, q_g, r_g [rad/s] at air coordinates ``X`` [m]
        ((len(X), 4) without q_g, r_g for a record made with ``rates=False``)."""
        X = np.ascontiguousarray(np.atleast_1d(np.asarray(X, float)))
        out = np.empty((X.shape[0], self.coef.shape[0]))
        spline_eval(self.coef, self.x0, 1.0 / self.dx, X, out)
        return out


def record_knots(length_m: float, L_max: float, dx: float, max_knots: int = 1 << 23) -> int:
    """Knots of a record covering ``length_m`` [m] and at least 256 scale lengths (so that the
    spectrum is resolved well below 1/L), rounded up to a power of two; ValueError beyond
    ``max_knots``."""
    need = max(length_m, 256.0 * L_max) / dx
    n = 1 << max(int(math.ceil(math.log2(need))), 4)
    if n > max_knots:
        raise ValueError(
            f"a turbulence record of {length_m:.0f} m needs {n} knots (limit {max_knots}): "
            "shorten the run"
        )
    return n


def frozen_field(
    params: TurbulenceParameters,
    seed: int,
    length_m: float,
    span: float,
    x0: float = -1000.0,
    cutoff_wavelength: float = 10.0,
    rates: bool = True,
) -> FrozenField:
    """Synthesise a seeded frozen field covering X in [x0, x0 + length_m] without repeating.

    Fourier coefficients of each component at O_k = 2 pi k / P, k = 1 ... n/2 - 1, are
    (a_k - i b_k)/2 sqrt(Phi(O_k) dO), a_k, b_k independent standard normal (so the record is a
    Gaussian process with variance sum Phi dO); zero above 2 pi / ``cutoff_wavelength``. u, v, w
    and p_g draw from four independent streams of ``numpy.random.SeedSequence(seed)``; q_g and r_g
    are w and v through the MIL-F-8785C filters (-iO / (1 + i 4b O/pi), iO / (1 + i 3b O/pi)).
    The knot spacing is cutoff_wavelength / 16. ``rates=False``: u, v, w and p_g only (the
    same numbers; a wind source adds no q_g, r_g: the points it samples see those gradients).
    """
    if not (2.0 <= cutoff_wavelength <= 1000.0):
        raise ValueError(f"cutoff wavelength {cutoff_wavelength!r} m: expected 2 ... 1000 m")
    dx = cutoff_wavelength / 16.0
    n = record_knots(length_m, max(params.L_u, params.L_w), dx)
    nk = n // 2 + 1  # rfft bins k = 0 ... n/2
    dO = 2.0 * math.pi / (n * dx)
    # the bins kept, k = 1 ... k_hi (about n/16 of them: 16 knots per cutoff wavelength); every
    # other coefficient is zero, so only these are computed (the same numbers, element by element)
    k = np.arange(1, nk)
    O = 2.0 * math.pi * k / (n * dx)
    k_hi = int(np.count_nonzero((k < n // 2) & (O <= 2.0 * math.pi / cutoff_wavelength)))
    k, O = k[:k_hi], O[:k_hi]
    streams = np.random.SeedSequence(int(seed)).spawn(4)
    phis = (
        spectrum("u", O, params.sigma_u, params.L_u, params.model),
        spectrum("v", O, params.sigma_v, params.L_v, params.model),
        spectrum("w", O, params.sigma_w, params.L_w, params.model),
        roll_spectrum(O, params.sigma_w, params.L_w, span),
    )
    Z = np.zeros((6 if rates else 4, nk), complex)
    Zk = Z[:, 1 : 1 + k_hi]
    for i, (ss, phi) in enumerate(zip(streams, phis, strict=True)):
        # a_k, b_k: the stream's first nk and next nk normals (a (2, nk) draw), of which the
        # kept bins' are drawn; the draws after b's last kept bin are never used
        rng = np.random.default_rng(ss)
        a = rng.standard_normal(nk)[1 : 1 + k_hi]
        b = rng.standard_normal(1 + k_hi)[1:]
        Zk[i] = 0.5 * (a - 1j * b) * np.sqrt(phi * dO)
    if rates:
        iO = 1j * O
        Zk[4] = -Zk[2] * iO / (1.0 + 4.0 * span / math.pi * iO)  # q_g = -dw/dx, lagged
        Zk[5] = Zk[1] * iO / (1.0 + 3.0 * span / math.pi * iO)  # r_g = dv/dx, lagged
    Zk /= quintic_symbol(2.0 * math.pi * k / n)
    coef = np.fft.irfft(Z, n=n, axis=1, norm="forward")
    return FrozenField(
        params, int(seed), float(span), float(x0), dx, np.ascontiguousarray(coef), cutoff_wavelength
    )


@njit
def spline_eval(coef, x0, inv_dx, X, out):
    """out[i, c] = sum_j coef[c, j] beta5((X[i] - x0)/dx - j), periodic in j (quintic B-spline
    beta5; the six weights of the segment are its polynomial pieces)."""
    nc, n = coef.shape
    for i in range(X.shape[0]):
        s = (X[i] - x0) * inv_dx
        fl = math.floor(s)
        t = s - fl
        j0 = int(fl) - 2
        t2 = t * t
        t3 = t2 * t
        t4 = t3 * t
        t5 = t4 * t
        u = 1.0 - t
        w0 = u * u * u * u * u
        w1 = 5 * t5 - 20 * t4 + 20 * t3 + 20 * t2 - 50 * t + 26
        w2 = -10 * t5 + 30 * t4 - 60 * t2 + 66
        w3 = 10 * t5 - 20 * t4 - 20 * t3 + 20 * t2 + 50 * t + 26
        w4 = -5 * t5 + 5 * t4 + 10 * t3 + 10 * t2 + 5 * t + 1
        w5 = t5
        i0 = j0 % n
        i1 = (j0 + 1) % n
        i2 = (j0 + 2) % n
        i3 = (j0 + 3) % n
        i4 = (j0 + 4) % n
        i5 = (j0 + 5) % n
        for c in range(nc):
            out[i, c] = (
                w0 * coef[c, i0]
                + w1 * coef[c, i1]
                + w2 * coef[c, i2]
                + w3 * coef[c, i3]
                + w4 * coef[c, i4]
                + w5 * coef[c, i5]
            ) / 120.0


def wind_T(field: FrozenField, V: float, t: float, p_T, y_ref: float = 0.0) -> np.ndarray:
    """Air velocity [m/s] in S_T added to the free stream at points ``p_T`` (n, 3) [m] and time
    ``t`` [s]: the record at X = p_x + V t (Taylor), with the rolling gust as a spanwise gradient,
    w += p_g (p_y - y_ref): a wing of any span sees p_g as an equivalent rolling rate of the air
    (its air-relative roll rate is p - p_g, p_g = dw/dy). q_g and r_g are not added: they are the
    along-track gradients of w and v, which the sampled points themselves see."""
    p = np.ascontiguousarray(np.atleast_2d(np.asarray(p_T, float)))
    out = np.zeros((p.shape[0], 3))
    wind_kernel(field.coef[:4], field.x0, 1.0 / field.dx, V * t, y_ref, p, out)
    return out


@njit
def wind_kernel(coef, x0, inv_dx, Vt, y_ref, p, out):
    """out[i] += (u, v, w + p_g (y - y_ref)) of the record at X = p[i, 0] + Vt (see
    :func:`wind_T`); one call per right-hand side."""
    n = p.shape[0]
    wind_kernel_into(coef, x0, inv_dx, Vt, y_ref, p, out, np.empty(n), np.empty((n, coef.shape[0])))


@njit
def wind_kernel_into(coef, x0, inv_dx, Vt, y_ref, p, out, X, s):
    """:func:`wind_kernel` with caller-owned scratch ``X`` (n,) and ``s`` (n, 4) (no allocation;
    the fused wind path of ``boomdyn.sim.aerosource``)."""
    for i in range(p.shape[0]):
        X[i] = p[i, 0] + Vt
    spline_eval(coef, x0, inv_dx, X, s)
    for i in range(p.shape[0]):
        out[i, 0] += s[i, 0]
        out[i, 1] += s[i, 1]
        out[i, 2] += s[i, 2] + s[i, 3] * (p[i, 1] - y_ref)
