"""Tests of planners.gaits: the gait records, schedules of the four gaits, phases, eq. (11)."""

import numpy as np
import pytest

from planners.gaits import (
    DEFAULT_LEGS,
    GAITS,
    PHASE_TOL,
    Gait,
    GaitRecord,
    RollModel,
    StabilityCriterion,
    contact_schedule,
    gait_record,
    make_gait,
    stride_for_speed,
    walking_speed,
)
from quadruped_dyn.exceptions import InvalidInput, UnknownGait, UnknownLeg

T = 0.6
# Midpoints of 1000 equal slices of one period: no sample lies on a phase boundary.
MID = (np.arange(1000) + 0.5) / 1000 * T


def down(gait, phase_fraction):
    """Set of legs on the floor at a phase (fraction of the period)."""
    flags = gait.in_stance(phase_fraction * T, T)
    return {leg for leg, f in zip(gait.legs, flags, strict=True) if f}


@pytest.mark.parametrize(
    ("name", "first", "second"),
    [
        ("trot", {"FR", "HL"}, {"FL", "HR"}),
        ("pace", {"FR", "HR"}, {"FL", "HL"}),
        ("bound", {"FR", "FL"}, {"HR", "HL"}),
    ],
)
def test_pair_gaits_alternate_pairs(name, first, second):
    gait = make_gait(name)
    assert gait.duty_factor == 0.5  # eq. (4)
    assert gait.legs == DEFAULT_LEGS
    for ph in (0.0, 0.1, 0.25, 0.49):
        assert down(gait, ph) == first
    for ph in (0.5, 0.6, 0.75, 0.99):
        assert down(gait, ph) == second


@pytest.mark.parametrize("name", ["trot", "pace", "bound"])
def test_pair_gaits_always_two_legs_down(name):
    sched = contact_schedule(make_gait(name), T, MID)
    np.testing.assert_array_equal(sched.sum(axis=1), 2)
    # Including the exact boundaries (each leg belongs to exactly one phase).
    edges = contact_schedule(make_gait(name), T, np.array([0.0, T / 2, T, 1.5 * T, 7 * T]))
    np.testing.assert_array_equal(edges.sum(axis=1), 2)


def test_crawl_sequence_and_three_legs_down():
    gait = make_gait("crawl")
    assert gait.duty_factor == 0.75
    sched = contact_schedule(gait, T, MID)
    np.testing.assert_array_equal(sched.sum(axis=1), 3)
    # Footfall order HL, FL, HR, FR, a quarter period apart: the leg up is the next to land.
    assert set(gait.legs) - down(gait, 0.1) == {"FL"}
    assert set(gait.legs) - down(gait, 0.35) == {"HR"}
    assert set(gait.legs) - down(gait, 0.6) == {"FR"}
    assert set(gait.legs) - down(gait, 0.85) == {"HL"}
    touchdown = {leg: gait.phase_offsets[gait.leg_index(leg)] for leg in gait.legs}
    assert sorted(touchdown, key=touchdown.get) == ["HL", "FL", "HR", "FR"]
    np.testing.assert_allclose(np.diff(sorted(touchdown.values())), 0.25, rtol=0, atol=0)


def test_trot_alpha_06_four_leg_phases():
    alpha = 0.6
    gait = make_gait("trot", duty_factor=alpha)
    n = 100_000
    t = (np.arange(n) + 0.5) / n * T
    count = contact_schedule(gait, T, t).sum(axis=1)
    assert set(np.unique(count)) == {2, 4}
    four = count == 4
    # Two 4-leg phases per period, each (alpha - 1/2) T long: at [0, 0.1T) and [0.5T, 0.6T).
    assert np.count_nonzero(np.diff(four.astype(int)) == 1) == 1  # one rising edge inside
    np.testing.assert_allclose(four.mean(), 2 * (alpha - 0.5), atol=1.0 / n)
    assert four[t < 0.1 * T].all() and four[(t > 0.5 * T) & (t < 0.6 * T)].all()
    assert not four[(t > 0.1 * T) & (t < 0.5 * T)].any()


def test_phase_progress_and_start_time():
    gait = make_gait("trot", duty_factor=0.6)
    t = np.array([0.0, 0.12, 0.3, 0.36, 0.5, 0.95])  # T = 0.6
    stance, s, start = gait.phase(t, T)
    fr = gait.leg_index("FR")  # touches down at 0, lifts off at 0.36
    np.testing.assert_array_equal(stance[:, fr], [True, True, True, False, False, True])
    np.testing.assert_allclose(s[:, fr], [0, 0.12 / 0.36, 0.3 / 0.36, 0, 0.14 / 0.24, 0.35 / 0.36])
    np.testing.assert_allclose(start[:, fr], [0, 0, 0, 0.36, 0.36, 0.6], atol=1e-15)
    hr = gait.leg_index("HR")  # stance over [0.3, 0.66), swing over [0.66, 0.9), then stance
    np.testing.assert_array_equal(stance[:, hr], [True, False, True, True, True, True])
    np.testing.assert_allclose(start[:, hr], [-0.3, 0.06, 0.3, 0.3, 0.3, 0.9], atol=1e-15)
    # The time since the phase began is s * duration.
    dur = np.where(stance, gait.stance_duration(T), gait.swing_duration(T))
    np.testing.assert_allclose(start + s * dur, np.broadcast_to(t[:, None], s.shape), atol=1e-15)
    assert ((s >= 0) & (s < 1)).all()


def test_scalar_time_shapes():
    gait = make_gait("pace")
    stance, s, start = gait.phase(0.1, T)
    assert stance.shape == s.shape == start.shape == (4,)
    assert gait.in_stance(0.1, T).shape == (4,)
    assert gait.in_stance(MID, T).shape == (MID.size, 4)


def test_boundaries_are_deterministic():
    gait = make_gait("trot")
    fr = gait.leg_index("FR")
    # Exactly at lift-off (t = T/2) the leg is in swing with s = 0; exactly at touch-down in stance.
    stance, s, start = gait.phase(np.array([T / 2, T, 0.0]), T)
    np.testing.assert_array_equal(stance[:, fr], [False, True, True])
    np.testing.assert_array_equal(s[:, fr], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(start[:, fr], [T / 2, T, 0.0], rtol=0, atol=1e-15)
    # Times that miss a boundary by rounding errors are classified as if exact.
    assert 0.1 + 0.2 != 0.3
    t_round = np.array([0.1 + 0.2, sum([0.1] * 6), np.nextafter(0.3, 0.0), np.nextafter(0.6, 0.0)])
    stance, s, start = gait.phase(t_round, T)
    np.testing.assert_array_equal(stance[:, fr], [False, True, False, True])
    np.testing.assert_array_equal(s[:, fr], [0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(start[:, fr], [0.3, 0.6, 0.3, 0.6], rtol=0, atol=1e-15)
    # Just outside the tolerance, the sample is inside the previous phase.
    eps = 10 * PHASE_TOL * T
    assert gait.in_stance(T / 2 - eps, T)[fr]
    assert not gait.in_stance(T - eps, T)[fr]
    # Many periods later and at negative times the same holds.
    k = np.arange(-5, 200)
    np.testing.assert_array_equal(gait.in_stance(k * T + T / 2, T)[:, fr], False)
    np.testing.assert_array_equal(gait.in_stance(k * T, T)[:, fr], True)


def test_custom_leg_names_and_lookup():
    gait = make_gait("trot", legs=("rf", "rh", "lf", "lh"))
    assert gait.legs == ("rf", "rh", "lf", "lh")
    assert gait.leg_index("lh") == 3
    assert gait.phase_offsets[gait.leg_index("rf")] == gait.phase_offsets[gait.leg_index("lh")]
    with pytest.raises(UnknownLeg, match="FR.*valid: rf, rh, lf, lh"):
        gait.leg_index("FR")


def test_durations():
    gait = make_gait("crawl", duty_factor=0.8)
    assert gait.stance_duration(0.5) == pytest.approx(0.4, abs=1e-15)
    assert gait.swing_duration(0.5) == pytest.approx(0.1, abs=1e-15)
    assert make_gait("trot").swing_duration(0.8) == 0.4  # eq. (7): T0 = T/2


def test_walking_speed_eq11():
    # eq. (11): V_G = 2 S / T at alpha = 0.5.
    assert walking_speed(0.3, 0.8) == pytest.approx(2 * 0.3 / 0.8, rel=1e-15)
    assert walking_speed(0.3, 0.8, 0.5) == walking_speed(0.3, 0.8)
    # General duty factor: S / (alpha T).
    assert walking_speed(0.3, 0.8, 0.75) == pytest.approx(0.3 / 0.6, rel=1e-15)
    assert stride_for_speed(walking_speed(0.21, 0.7, 0.6), 0.7, 0.6) == pytest.approx(
        0.21, rel=1e-14
    )
    v = walking_speed(np.array([0.0, 0.1, 0.2]), 0.5)
    np.testing.assert_allclose(v, [0.0, 0.4, 0.8], rtol=1e-15)
    assert walking_speed(0.0, 1.0) == 0.0


def test_gait_dataclass_validation():
    Gait("custom", 0.4, (0.0, 0.5), ("A", "B"))  # any alpha in (0, 1) for a custom gait
    with pytest.raises(InvalidInput, match="duty_factor.*\\(0, 1\\)"):
        Gait("x", 1.0, (0.0, 0.5), ("A", "B"))
    with pytest.raises(InvalidInput, match="duty_factor"):
        Gait("x", float("nan"), (0.0, 0.5), ("A", "B"))
    with pytest.raises(InvalidInput, match="offset of leg B must be in \\[0, 1\\)"):
        Gait("x", 0.5, (0.0, 1.0), ("A", "B"))
    with pytest.raises(InvalidInput, match="one offset per leg"):
        Gait("x", 0.5, (0.0,), ("A", "B"))
    with pytest.raises(InvalidInput, match="unique"):
        Gait("x", 0.5, (0.0, 0.5), ("A", "A"))
    with pytest.raises(InvalidInput, match="name"):
        Gait("", 0.5, (0.0, 0.5), ("A", "B"))


def test_make_gait_errors():
    with pytest.raises(UnknownGait, match="gallop.*valid: bound, crawl, pace, trot"):
        make_gait("gallop")
    assert set(GAITS) == {"trot", "pace", "bound", "crawl"}
    with pytest.raises(InvalidInput, match="trot needs a duty factor in \\[0.5, 1\\), got 0.4"):
        make_gait("trot", duty_factor=0.4)
    with pytest.raises(InvalidInput, match="duty_factor"):
        make_gait("pace", duty_factor=1.0)
    with pytest.raises(InvalidInput, match="crawl needs a duty factor in \\[0.75, 1\\)"):
        make_gait("crawl", duty_factor=0.6)
    with pytest.raises(InvalidInput, match="legs.*need 4 names"):
        make_gait("trot", legs=("A", "B", "C"))
    with pytest.raises(InvalidInput, match="unique"):
        make_gait("trot", legs=("A", "B", "C", "A"))
    assert make_gait("TROT").name == "trot"


def test_time_and_period_errors():
    gait = make_gait("trot")
    with pytest.raises(InvalidInput, match="period.*positive"):
        gait.in_stance(0.1, 0.0)
    with pytest.raises(InvalidInput, match="period"):
        gait.phase(0.1, float("inf"))
    with pytest.raises(InvalidInput, match="finite"):
        gait.in_stance(np.array([0.0, np.nan]), T)
    with pytest.raises(InvalidInput, match="shape \\(2, 2\\)"):
        gait.in_stance(np.zeros((2, 2)), T)
    with pytest.raises(InvalidInput, match="times.*1-D"):
        contact_schedule(gait, T, 0.1)


def test_speed_errors():
    with pytest.raises(InvalidInput, match="stride.*>= 0"):
        walking_speed(-0.1, 0.8)
    with pytest.raises(InvalidInput, match="period.*> 0"):
        walking_speed(0.1, 0.0)
    with pytest.raises(InvalidInput, match="stride.*finite"):
        walking_speed(np.nan, 0.8)
    with pytest.raises(InvalidInput, match="duty_factor.*\\(0, 1\\)"):
        walking_speed(0.1, 0.8, 1.0)
    with pytest.raises(InvalidInput, match="speed.*>= 0"):
        stride_for_speed(-1.0, 0.8)
    with pytest.raises(InvalidInput, match="period.*finite"):
        stride_for_speed(1.0, np.inf)


# ---- the registry: one record per gait -----------------------------------------------------------


def test_registry_holds_one_record_per_gait():
    assert list(GAITS) == sorted(GAITS)  # the order of "valid: ..." messages
    with pytest.raises(TypeError):
        GAITS["gallop"] = GAITS["trot"]  # read only
    for name, record in GAITS.items():
        assert record.name == name and gait_record(name.upper()) is record
        gait = make_gait(name)
        assert gait.phase_offsets == record.phase_offsets
        assert gait.duty_factor == record.duty_factor
        lo, hi = record.duty_factor_range
        assert make_gait(name, duty_factor=lo).duty_factor == lo
        with pytest.raises(InvalidInput, match=f"{name} needs a duty factor"):
            make_gait(name, duty_factor=hi)
        # every gait has a stability criterion or says why it has none (exactly one)
        assert (record.stability is None) != (record.no_stability_reason == "")
    assert {r.name: r.stability for r in GAITS.values()} == {
        "trot": StabilityCriterion.DIAGONAL_PENDULUM,
        "pace": StabilityCriterion.LATERAL_PENDULUM,
        "bound": StabilityCriterion.PITCH_PENDULUM,
        "crawl": StabilityCriterion.STATIC_MARGIN,
    }
    assert {r.name: r.roll_model for r in GAITS.values()} == {
        "trot": RollModel.DIAGONAL_PENDULUM,
        "pace": RollModel.LATERAL_PENDULUM,
        "bound": RollModel.PITCH_PENDULUM,
        "crawl": RollModel.TRIANGLE_SWAY,
    }
    with pytest.raises(UnknownGait, match="gallop.*valid: bound, crawl, pace, trot"):
        gait_record("gallop")


@pytest.mark.parametrize("name", sorted(GAITS))
def test_stance_sets_and_support_pairs_follow_the_schedule(name):
    record = GAITS[name]
    for alpha in (record.duty_factor, record.duty_factor + 0.1):
        gait = make_gait(name, duty_factor=alpha)
        n = 4000
        phases = (np.arange(n) + 0.5) / n
        sched = contact_schedule(gait, T, phases * T)
        sets = record.stance_sets(alpha)
        starts = [s for s, _ in sets]
        assert starts == sorted(starts)
        for ph, flags in zip(phases, sched, strict=True):
            # the support of the last set that started at or before ph (the first one wraps)
            current = [roles for s, roles in sets if s <= ph]
            roles = current[-1] if current else sets[-1][1]
            assert roles == frozenset(np.flatnonzero(flags)), (alpha, ph)
        assert min(len(r) for _, r in sets) == sched.sum(axis=1).min() >= 1  # no flight
    pairs = record.support_pairs
    if name == "crawl":
        assert pairs is None
        assert [sorted(r) for _, r in record.stance_sets()] == [
            [0, 1, 3],
            [0, 2, 3],
            [1, 2, 3],
            [0, 1, 2],
        ]
    else:
        # at alpha = 0.5 the first pair holds the first half period, the second the other half
        assert [r for _, r in record.stance_sets(0.5)] == [frozenset(p) for p in pairs]
        assert sets[0][0] == 0.0


def _record(**changes):
    fields = dict(
        name="test",
        summary="a test record",
        phase_offsets=(0.0, 0.5, 0.5, 0.0),
        duty_factor=0.5,
        duty_factor_range=(0.5, 1.0),
        roll_model=RollModel.DIAGONAL_PENDULUM,
        stability=StabilityCriterion.DIAGONAL_PENDULUM,
    )
    return GaitRecord(**{**fields, **changes})


def test_a_new_gait_is_one_record():
    amble = _record(
        name="amble",
        phase_offsets=(0.75, 0.5, 0.25, 0.0),
        roll_model=RollModel.NONE,
        stability=None,
        no_stability_reason="no pendulum model",
    )
    gait = amble.gait(legs=("rf", "rh", "lf", "lh"))
    assert gait.name == "amble" and gait.legs == ("rf", "rh", "lf", "lh")
    sched = contact_schedule(gait, T, MID)
    np.testing.assert_array_equal(sched.sum(axis=1), 2)  # alpha 0.5, four beats: two legs down
    assert amble.support_pairs is None


def test_record_validation():
    _record()  # valid
    with pytest.raises(InvalidInput, match="lower-case"):
        _record(name="Trot")
    with pytest.raises(InvalidInput, match="4 offsets"):
        _record(phase_offsets=(0.0, 0.5, 0.5))
    with pytest.raises(InvalidInput, match="4 offsets"):
        _record(phase_offsets=(0.0, 0.5, 0.5, 1.0))
    with pytest.raises(InvalidInput, match="low <= default < high"):
        _record(duty_factor=0.4)
    with pytest.raises(InvalidInput, match="flight phase"):
        _record(duty_factor=0.4, duty_factor_range=(0.4, 1.0))
    with pytest.raises(InvalidInput, match="exactly one"):
        _record(no_stability_reason="both given")
    with pytest.raises(InvalidInput, match="exactly one"):
        _record(stability=None)
    with pytest.raises(InvalidInput, match="lateral_pendulum needs the support pairs"):
        _record(stability=StabilityCriterion.LATERAL_PENDULUM)  # trot's pairs are diagonal
    with pytest.raises(InvalidInput, match="pitch_pendulum needs the support pairs"):
        _record(
            phase_offsets=(0.75, 0.5, 0.25, 0.0),
            roll_model=RollModel.NONE,
            stability=StabilityCriterion.PITCH_PENDULUM,
        )
    with pytest.raises(InvalidInput, match="static_margin needs three legs"):
        _record(stability=StabilityCriterion.STATIC_MARGIN)  # trot has two-leg phases
    with pytest.raises(InvalidInput, match="roll_model.*lateral_pendulum needs the support pairs"):
        _record(roll_model=RollModel.LATERAL_PENDULUM)  # a pace roll on trot's diagonal pairs
    assert GAITS["bound"].pair(1) == (1, 3)
    with pytest.raises(InvalidInput, match="crawl does not use its legs in pairs"):
        GAITS["crawl"].pair(0)
    with pytest.raises(InvalidInput, match="index"):
        GAITS["trot"].pair(2)
    with pytest.raises(InvalidInput, match="duty_factor"):
        GAITS["trot"].stance_sets(1.0)
    with pytest.raises(InvalidInput, match="must be a number"):
        make_gait("trot", duty_factor="fast")
