"""The turbulence source's record reuse (boomdyn.sim.wind_turbulence): a campaign's two arms fly
the same air, synthesised once. Reuse gives the bits a fresh synthesis gives, the shared record
is read-only (no source can change another's air), and at most RECORDS_MAX_BYTES are kept."""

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


def test_reused_record_has_fresh_bits_and_no_source_changes_another(monkeypatch):
    a = _build()
    b = _build()  # from the kept record
    params = tb.turbulence_parameters("moderate", 6000.0)
    length = V * 20.0 + 2.0 * wt.X_MARGIN + 100.0
    fresh = tb.frozen_field(params, 3, length, SPAN, x0=-1100.0, rates=False)
    assert a.field.coef.tobytes() == b.field.coef.tobytes() == fresh.coef.tobytes()
    for src in (a, b):  # shared, read-only: writing it in place is refused, nothing changes
        with pytest.raises(ValueError, match="read-only"):
            src.field.coef[:] = 0.0
        with pytest.raises(ValueError, match="read-only"):
            src._coef[0, 0] = 1.0
    assert _build().field.coef.tobytes() == fresh.coef.tobytes()
    # a record too large to keep is read-only all the same
    monkeypatch.setattr(wt, "RECORDS_MAX_BYTES", 1)
    wt._RECORDS.clear()
    big = _build(seed=11)
    assert not wt._RECORDS and not big.field.coef.flags.writeable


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
