"""The turbulence source's record reuse (boomdyn.sim.wind_turbulence): a campaign's two arms fly
the same air, synthesised once. Reuse gives the bits a fresh synthesis gives, never shares an
array between sources, and keeps at most RECORDS_MAX_BYTES."""

import numpy as np
import pytest

from aero import turbulence as tb
from boomdyn.sim import wind_turbulence as wt

V, SPAN = 200.0, 9.144


@pytest.fixture(autouse=True)
def _empty_records(monkeypatch):
    monkeypatch.setattr(wt, "_RECORDS", type(wt._RECORDS)())
    yield


def _build(seed=3, duration=20.0, level="moderate"):
    return wt.TurbulenceWind.build(level, seed, duration, 6000.0, V, SPAN)


def test_reused_record_has_fresh_bits_and_own_array():
    a = _build()
    b = _build()  # from the kept record
    params = tb.turbulence_parameters("moderate", 6000.0)
    length = V * 20.0 + 2.0 * wt.X_MARGIN + 100.0
    fresh = tb.frozen_field(params, 3, length, SPAN, x0=-1100.0, rates=False)
    assert a.field.coef.tobytes() == b.field.coef.tobytes() == fresh.coef.tobytes()
    assert not np.shares_memory(a.field.coef, b.field.coef)
    a.field.coef[:] = 0.0  # one source changed in place leaves the others' air alone
    c = _build()
    assert c.field.coef.tobytes() == fresh.coef.tobytes()
    assert b.field.coef.tobytes() == fresh.coef.tobytes()


def test_other_arguments_other_record():
    a, b, c = _build(seed=3), _build(seed=4), _build(seed=3, level="light")
    assert a.field.coef.tobytes() != b.field.coef.tobytes()
    assert a.field.coef.tobytes() != c.field.coef.tobytes()


def test_records_kept_are_bounded_in_bytes(monkeypatch):
    one = _build(seed=1).field.coef.nbytes
    monkeypatch.setattr(wt, "RECORDS_MAX_BYTES", 2 * one)
    wt._RECORDS.clear()
    for seed in range(1, 6):
        _build(seed=seed)
        assert sum(f.coef.nbytes for f in wt._RECORDS.values()) <= 2 * one
    assert [k[1] for k in wt._RECORDS] == [4, 5]  # the newest kept
    monkeypatch.setattr(wt, "RECORDS_MAX_BYTES", one - 1)  # too large to keep: not kept
    wt._RECORDS.clear()
    _build(seed=9)
    assert not wt._RECORDS
