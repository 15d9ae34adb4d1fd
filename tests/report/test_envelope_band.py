"""Fig. 8 and 9's band: where the distance curves can be over every timing of the
execution envelope, checked against re-timed rollouts (corners and interior)."""

from __future__ import annotations

import numpy as np
import pytest

from swarmplan.report.data import build_report_data
from swarmplan.report.figures import max_distance_figure, min_distance_figure
from swarmplan.timeline import positions_at

DELAY_S, SPEED_PCT = 20.0, 5.0


@pytest.fixture(scope="module")
def enveloped(scenario, plan_factory):
    out = {}
    for flown in (False, True):
        plan = plan_factory(scenario, flown=flown)
        plan["tolerance"] = {"delay_s": DELAY_S, "speed_pct": SPEED_PCT}
        if flown:
            plan["constraint_mode"] = "flyable"
        out[flown] = build_report_data(scenario, plan)
    return out


def _retimed(data, delays, factors) -> np.ndarray:
    """(n_pairs, n_times) distances with each vehicle late by ``delays`` and at ``factors``
    times its speed."""
    pos = np.stack([positions_at(p.motion_path, p.speed_mps * f, p.departure_s + d, data.times)
                    for p, d, f in zip(data.platforms, delays, factors)])
    ii, jj = np.array([p.i for p in data.pairs]), np.array([p.j for p in data.pairs])
    return np.linalg.norm(pos[ii] - pos[jj], axis=-1)


@pytest.mark.parametrize("flown", [False, True])
def test_the_band_holds_the_nominal_curve_and_every_retimed_one(enveloped, flown):
    data = enveloped[flown]
    n = len(data.platforms)
    g = np.random.default_rng(7)
    timings = [(np.zeros(n), np.ones(n))]  # as planned
    for _ in range(40):  # interior and corner timings, each vehicle on its own
        corner = g.random() < 0.3
        d = g.choice([0.0, DELAY_S], n) if corner else g.uniform(0.0, DELAY_S, n)
        s = g.choice([-1.0, 1.0], n) if corner else g.uniform(-1.0, 1.0, n)
        timings.append((d, 1.0 + s * SPEED_PCT / 100.0))
    seps = [d for d in data.domains if data.min_distance(d) is not None]
    cats = [c for c in data.categories() if data.max_distance(c) is not None]
    assert seps and cats
    tol = 1e-6
    widths = []
    for dom in seps:
        lo, hi = data.min_band(dom)
        curve, _ = data.min_distance(dom)
        rows = [k for k, p in enumerate(data.pairs) if p.category == (dom, dom) and p.safe_distance_m is not None]
        assert np.all(lo <= curve + tol) and np.all(curve <= hi + tol)
        for d, f in timings:
            c = _retimed(data, d, f)[rows].min(axis=0)
            assert np.all(lo <= c + tol) and np.all(c <= hi + tol)
        widths.append((hi - lo).max())
    for cat in cats:
        lo, hi = data.max_band(cat)
        curve, _ = data.max_distance(cat)
        rows = [k for k, p in enumerate(data.pairs) if p.category == cat and p.range_m is not None]
        assert np.all(lo <= curve + tol) and np.all(curve <= hi + tol)
        for d, f in timings:
            c = _retimed(data, d, f)[rows].max(axis=0)
            assert np.all(lo <= c + tol) and np.all(c <= hi + tol)
        widths.append((hi - lo).max())
    # Not a trivial band: 20 s at 20-30 m/s moves a vehicle hundreds of metres.
    assert min(widths) > 100.0


def test_the_band_is_tight_for_one_vehicle_held_still(enveloped):
    # At t = 0 every vehicle rests at its start whatever its timing: the band is a line.
    data = enveloped[False]
    dom = next(d for d in data.domains if data.min_distance(d) is not None)
    lo, hi = data.min_band(dom)
    curve, _ = data.min_distance(dom)
    assert lo[0] == pytest.approx(curve[0]) and hi[0] == pytest.approx(curve[0])


def test_figures_shade_the_band_only_with_an_envelope(enveloped, data):
    for fig in (min_distance_figure(enveloped[False]), max_distance_figure(enveloped[False])):
        gids = [c.get_gid() for ax in fig.axes for c in ax.collections]
        assert any(g and g.startswith("band:") for g in gids)
    assert data.min_band(data.domains[0]) is None  # the hand-built plan records no envelope
    for fig in (min_distance_figure(data), max_distance_figure(data)):
        assert not any((c.get_gid() or "").startswith("band:") for ax in fig.axes for c in ax.collections)


def test_a_vehicle_that_stays_has_a_band_of_one_point(scenario, plan_factory):
    # Start = finish, no waypoints, flyable: its flown path is a single point.
    sc = {**scenario, "platforms": [dict(p) for p in scenario["platforms"]]}
    for p in sc["platforms"][:2]:
        p["finish"], p["waypoints"] = p["start"], 0
    plan = plan_factory(sc, flown=True)
    plan["tolerance"] = {"delay_s": DELAY_S, "speed_pct": SPEED_PCT}
    plan["constraint_mode"] = "flyable"
    data = build_report_data(sc, plan)
    for dom in data.domains:
        band = data.min_band(dom)
        if band is not None:
            assert np.isfinite(band[0]).all() and np.isfinite(band[1]).all()
    min_distance_figure(data)
    max_distance_figure(data)


def test_two_vehicles_that_stay_together_have_a_band_at_zero():
    # Both rest at one point for the whole (empty) mission: the band is 0 m wide, at 0 m.
    from swarmplan import plan as make

    plat = {"domain": "sea", "start": [50, 50], "finish": [50, 50], "speed_mps": 1.0, "min_turn_radius_m": 1.0,
            "safety_radius_m": 5.0, "waypoints": 0}
    sc = {"name": "stay", "time_step_s": 5.0, "communication_range_m": {"sea-sea": None},
          "domains": {"sea": {"keep_in": {"type": "polygon", "points": [[0, 0], [100, 0], [100, 100], [0, 100]]}}},
          "platforms": [{"id": "V0", **plat}, {"id": "V1", **plat}]}
    data = build_report_data(sc, make(sc, seed=1, constraint_mode="flyable").to_dict())
    lo, hi = data.min_band("sea")
    assert np.all(lo == 0.0) and np.all(hi == 0.0)
    min_distance_figure(data)


def test_the_time_axis_reaches_the_envelopes_latest_arrival(enveloped, data):
    # Under the envelope a vehicle may arrive delay + travel / (1 - s) after its departure,
    # past the nominal mission end: the band (and any failure the check finds there) is drawn.
    d = enveloped[False]
    latest = max(v.departure_s + DELAY_S + v.travel_time_s / (1.0 - SPEED_PCT / 100.0) for v in d.mission.vehicles)
    assert latest > d.mission.mission_time_s + 1.0
    assert d.mission_time_s == pytest.approx(latest)
    assert data.mission_time_s == pytest.approx(data.mission.mission_time_s)  # no envelope: the nominal end
