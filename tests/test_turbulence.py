"""MIL-F-8785C turbulence: intensities and scale lengths against the standard's table and laws,
spectra against their variance integrals, the frozen record against the spectra (sigma, share of
variance below Omega = 1/L), the spline against scipy's B-spline, determinism and Taylor's shift."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import BSpline

from aero import turbulence as tb

V = 221.5  # Mach 0.7 at 6000 m [m/s]
SPAN = 9.144  # F-16 span [m]


def test_table_values_at_6000_m():
    """Linear interpolation of MIL-F-8785C Figure 7 between 15000 and 25000 ft, done by hand:
    h = 19685 ft is 46.85 % of the way; light 4.6 -> 2.7, moderate 8.0 -> 6.6, severe 22.1 ->
    20.0 ft/s."""
    f = (6000.0 / 0.3048 - 15000.0) / 10000.0
    for level, a, b in (("light", 4.6, 2.7), ("moderate", 8.0, 6.6), ("severe", 22.1, 20.0)):
        want = (a + f * (b - a)) * 0.3048
        got = tb.turbulence_parameters(level, 6000.0)
        assert got.sigma_u == got.sigma_v == got.sigma_w == pytest.approx(want, rel=1e-12)
        assert got.L_u == got.L_w == pytest.approx(533.4)
    assert tb.turbulence_parameters("moderate", 6000.0).sigma_w == pytest.approx(2.24, abs=0.01)
    assert tb.turbulence_parameters("light", 6000.0, "von_karman").L_u == pytest.approx(762.0)


def test_low_altitude_law_closed_form_at_1000_ft():
    """At h = 1000 ft, 0.177 + 0.000823 h = 1 exactly: L_u = L_w = 1000 ft and sigma_u = sigma_w
    = 0.1 W_20 (MIL-F-8785C 3.7.2.2); at 100 ft the law's own numbers."""
    p = tb.turbulence_parameters("moderate", 1000.0 * 0.3048)
    assert p.L_u == pytest.approx(304.8, rel=1e-3) and p.L_w == pytest.approx(304.8)
    assert p.sigma_u == pytest.approx(0.1 * 30 * 0.514444, rel=1e-3)
    assert p.sigma_w == pytest.approx(0.1 * 30 * 0.514444)
    p = tb.turbulence_parameters("severe", 100.0 * 0.3048)
    k = 0.177 + 0.0823
    assert p.L_w == pytest.approx(30.48)
    assert p.L_u == pytest.approx(100.0 / k**1.2 * 0.3048)
    assert p.sigma_u / p.sigma_w == pytest.approx(1.0 / k**0.4)


def test_transition_is_continuous():
    """Between 1000 and 2000 ft the values are interpolated: no jump at either end."""
    for h_ft in (1000.0, 2000.0):
        lo = tb.turbulence_parameters("light", (h_ft - 1e-6) * 0.3048)
        hi = tb.turbulence_parameters("light", (h_ft + 1e-6) * 0.3048)
        assert lo.sigma_w == pytest.approx(hi.sigma_w, rel=1e-6)
        assert lo.L_u == pytest.approx(hi.L_u, rel=1e-6)


def test_bad_inputs():
    with pytest.raises(ValueError, match="level"):
        tb.turbulence_parameters("extreme", 6000.0)
    with pytest.raises(ValueError, match="model"):
        tb.turbulence_parameters("light", 6000.0, model="kolmogorov")
    with pytest.raises(ValueError, match="sigma"):
        tb.turbulence_parameters("light", 6000.0, sigma_m_s=-1.0)
    with pytest.raises(ValueError, match="knots"):
        tb.record_knots(1e9, 533.4, 0.625)


@pytest.mark.parametrize("model", tb.MODELS)
@pytest.mark.parametrize("comp", ["u", "w"])
def test_spectra_integrate_to_the_variance(model, comp):
    """int_0^inf Phi dOmega = sigma^2 (quadrature, independent of the closed forms). The standard
    rounds von Karman's a = sqrt(pi) Gamma(5/6) / Gamma(1/3) = 1.33904 to 1.339, which moves the
    integral by ~1e-5; hence rel 1e-4."""
    val, _ = quad(lambda O: tb.spectrum(comp, O, 2.0, 533.4, model), 0, np.inf, limit=400)
    assert val == pytest.approx(4.0, rel=1e-4)


def test_roll_spectrum_matches_the_sigma_p_approximation():
    """MIL-HDBK-1797's sigma_p = 1.9 sigma_w / sqrt(L_w b) is an approximation of the integral of
    Phi_p; they agree to 2 % for the F-16 span at L_w = 533.4 m."""
    val, _ = quad(lambda O: tb.roll_spectrum(O, 1.0, 533.4, SPAN), 0, np.inf)
    assert math.sqrt(val) == pytest.approx(1.9 / math.sqrt(533.4 * SPAN), rel=0.02)


def test_spline_equals_scipy_bspline():
    """The compiled quintic evaluation equals scipy's BSpline on the same (wrapped) coefficients."""
    p = tb.turbulence_parameters("moderate", 6000.0)
    f = tb.frozen_field(p, 3, 5000.0, SPAN)
    c = f.coef[2]
    cc = np.r_[c[-3:], c, c[:3]]  # periodic wrap for the scipy spline
    knots = f.x0 + f.dx * (np.arange(cc.size + 6) - 6)
    x = np.linspace(-900.0, 3000.0, 1001)
    ref = BSpline(knots, cc, 5)(x)
    assert np.max(np.abs(ref - f.sample(x)[:, 2])) < 1e-11  # m/s: round-off


@pytest.fixture(scope="module")
def hour_record():
    """3600 s of gust at the receiver's CG (x = -37 m), 20 Hz, moderate, 6000 m, seed 2026."""
    p = tb.turbulence_parameters("moderate", 6000.0)
    f = tb.frozen_field(p, 2026, V * 3600.0 + 2000.0, SPAN)
    t = np.arange(0.0, 3600.0, 0.05)
    return p, f, t, f.sample(-37.0 + V * t)


def test_sigma_over_an_hour_within_10_percent(hour_record):
    """An hour is ~1500 scale lengths: the sample sigma's statistical error is ~3 %, and the 10 m
    cutoff removes < 0.3 % of the variance, so +-10 % holds with a wide margin."""
    p, _, _, s = hour_record
    for c, sigma in enumerate((p.sigma_u, p.sigma_v, p.sigma_w)):
        assert s[:, c].std() == pytest.approx(sigma, rel=0.10)


def test_share_of_variance_below_V_over_L(hour_record):
    """Periodogram of the whole record: the share below omega = V/L is 1/2 (u) and
    1/2 - 1/(2 pi) (v, w; derived in the module docstring) within +-0.05 (the statistical
    spread over one hour, found over several seeds, is ~0.015)."""
    p, _, t, s = hour_record
    dt = t[1] - t[0]
    w = 2.0 * math.pi * np.fft.rfftfreq(t.size, dt)
    want = (0.5, 0.5 - 1.0 / (2.0 * math.pi), 0.5 - 1.0 / (2.0 * math.pi))
    for c, (L, share) in enumerate(zip((p.L_u, p.L_v, p.L_w), want, strict=True)):
        X = np.abs(np.fft.rfft(s[:, c] - s[:, c].mean()))[1:] ** 2
        got = X[w[1:] <= V / L].sum() / X.sum()
        assert got == pytest.approx(share, abs=0.05)


def test_roll_gust_sigma(hour_record):
    """sigma of p_g equals the integral of Phi_p up to the cutoff (Omega_c = 2 pi / 10 m) within
    10 %."""
    p, f, _, s = hour_record
    Oc = 2.0 * math.pi / f.cutoff_wavelength
    val, _ = quad(lambda O: tb.roll_spectrum(O, p.sigma_w, p.L_w, SPAN), 0, Oc)
    assert s[:, 3].std() == pytest.approx(math.sqrt(val), rel=0.10)


def test_same_seed_same_air_other_seed_other_air():
    p = tb.turbulence_parameters("light", 6000.0)
    a = tb.frozen_field(p, 1, 3000.0, SPAN)
    b = tb.frozen_field(p, 1, 3000.0, SPAN)
    c = tb.frozen_field(p, 2, 3000.0, SPAN)
    assert a.coef.tobytes() == b.coef.tobytes()
    x = np.linspace(0.0, 2000.0, 500)
    assert np.max(np.abs(a.sample(x) - c.sample(x))) > 0.1 * p.sigma_u


def test_taylor_shift_and_spanwise_roll_gradient():
    """A point 15 m ahead meets at t the air that the CG meets 15/V s later; w varies along the
    span by p_g y."""
    p = tb.turbulence_parameters("moderate", 6000.0)
    f = tb.frozen_field(p, 5, 5000.0, SPAN)
    t = 0.3
    cg, tip = np.array([[-37.0, 0.0, 10.5]]), np.array([[-22.0, 0.0, 10.5]])
    a = tb.wind_T(f, V, t, tip)
    b = tb.wind_T(f, V, t + 15.0 / V, cg)
    assert np.allclose(a, b, rtol=0, atol=1e-12)
    left, right = cg + [0, -4.0, 0], cg + [0, 4.0, 0]
    pg = f.sample([-37.0 + V * t])[0, 3]
    dw = tb.wind_T(f, V, t, right)[0, 2] - tb.wind_T(f, V, t, left)[0, 2]
    assert dw == pytest.approx(8.0 * pg, rel=1e-12)


def test_pitch_gust_sigma_and_sign(hour_record):
    """q_g: sigma equals the integral of O^2 / (1 + (4 b O / pi)^2) Phi_w up to the cutoff within
    10 %, and q_g follows -dw/dx (the equivalent rotation's sign): positive correlation with the
    spline's own slope, differenced over 1 m."""
    p, f, t, s = hour_record
    Oc = 2.0 * math.pi / f.cutoff_wavelength

    def phi_q(O):
        return (
            O * O / (1.0 + (4.0 * SPAN * O / math.pi) ** 2) * tb.spectrum("w", O, p.sigma_w, p.L_w)
        )

    val, _ = quad(phi_q, 0, Oc, limit=200)
    assert s[:, 4].std() == pytest.approx(math.sqrt(val), rel=0.10)
    X = -37.0 + V * t
    dwdx = f.sample(X + 0.5)[:, 2] - f.sample(X - 0.5)[:, 2]
    assert np.corrcoef(s[:, 4], -dwdx)[0, 1] > 0.3


def _record_as_written(params, seed, length_m, span, cutoff):
    """The synthesis of :func:`tb.frozen_field`'s docstring written out plainly over every rfft
    bin (each stream's (2, n/2 + 1) normals, the spectra at every bin, zero outside the kept
    band): the reference for the faster synthesis, which computes only the kept bins."""
    dx = cutoff / 16.0
    n = tb.record_knots(length_m, max(params.L_u, params.L_w), dx)
    k = np.arange(n // 2 + 1)
    O = 2.0 * math.pi * k / (n * dx)
    dO = 2.0 * math.pi / (n * dx)
    keep = (k > 0) & (k < n // 2) & (O <= 2.0 * math.pi / cutoff)
    streams = np.random.SeedSequence(int(seed)).spawn(4)
    phis = [tb.spectrum(c, O, s, L, params.model) for c, s, L in (
        ("u", params.sigma_u, params.L_u), ("v", params.sigma_v, params.L_v),
        ("w", params.sigma_w, params.L_w))]  # fmt: skip
    phis.append(tb.roll_spectrum(O, params.sigma_w, params.L_w, span))
    Z = np.zeros((6, k.size), complex)
    for i, (ss, phi) in enumerate(zip(streams, phis, strict=True)):
        ab = np.random.default_rng(ss).standard_normal((2, k.size))
        Z[i] = np.where(keep, 0.5 * (ab[0] - 1j * ab[1]) * np.sqrt(phi * dO), 0.0)
    iO = 1j * O
    Z[4] = -Z[2] * iO / (1.0 + 4.0 * span / math.pi * iO)
    Z[5] = Z[1] * iO / (1.0 + 3.0 * span / math.pi * iO)
    return np.fft.irfft(Z / tb.quintic_symbol(2.0 * math.pi * k / n), n=n, axis=1, norm="forward")


def test_synthesis_of_kept_bins_only_gives_the_plain_records_bits():
    """frozen_field computes only the bins below the cutoff (about 1/8 of them) and draws only
    the normals they use: bit for bit the record of the plain formula (and its first four rows
    without the rates q_g, r_g), for levels, models,
    cutoffs (2 m to 1000 m: from most bins kept to a handful), lengths and spans drawn at
    random."""
    rng = np.random.default_rng(20261215)
    for trial in range(12):
        p = tb.turbulence_parameters(
            ("light", "moderate", "severe")[trial % 3],
            float(rng.uniform(100.0, 12000.0)),
            ("dryden", "von_karman")[trial % 2],
        )
        cut = float(rng.choice([2.0, 3.3, 10.0, 37.0, 250.0, 1000.0]))
        length, span = float(rng.uniform(10.0, 6000.0)), float(rng.uniform(5.0, 60.0))
        seed = int(rng.integers(0, 2**40))
        got = tb.frozen_field(p, seed, length, span, cutoff_wavelength=cut).coef
        want = _record_as_written(p, seed, length, span, cut)
        assert got.shape == want.shape and got.tobytes() == want.tobytes(), (trial, cut)
        # without the rates: the first four rows, the same bits
        got = tb.frozen_field(p, seed, length, span, cutoff_wavelength=cut, rates=False).coef
        assert got.shape == (4, want.shape[1]) and got.tobytes() == want[:4].tobytes()
