r"""Gaits, contact schedules and the walking speed of a steady symmetric walk (sec. 3, 5).

A steady walk (assumption 6) in which every leg moves alike except for a phase difference
(assumption 7) is described by a period :math:`T`, a duty factor :math:`\alpha` (the fraction of
the period a leg is on the floor) and one phase offset per leg. Here the offset of a leg is the
phase, as a fraction of the period, at which that leg **touches down**. Leg ``i`` is then in stance
while its phase

.. math:: \varphi_i(t) = (t / T - \mathrm{offset}_i) \bmod 1

lies in :math:`[0, \alpha)`, and in swing while it lies in :math:`[\alpha, 1)`.

Phase boundaries. Every phase is half open, ``[start, end)``: a sample exactly at a touch-down
belongs to the stance that begins there (with progress ``s = 0``), a sample exactly at a lift-off to
the swing that begins there. Samples closer than :data:`PHASE_TOL` periods to a boundary are treated
as lying exactly on it, so that times such as ``0.1 + 0.2`` or ``k * dt`` that miss a boundary by a
rounding error are classified deterministically, as if they were exact.

Every named gait is one :class:`GaitRecord` in the registry :data:`GAITS`: its touch-down
offsets, its duty factor (default and allowed range), the roll or balance model the planner gives
it (:class:`RollModel`) and the stability criterion that bounds its period
(:class:`StabilityCriterion`, evaluated by ``quadruped_dyn.analysis.criteria.stability``), or the
one-line reason it has none. :func:`make_gait` reads the record; adding a gait is adding one record
(docs/gaits.md). The symmetric gaits of sec. 3.1 use the legs in pairs (legs in the role order
fore-right, hind-right, fore-left, hind-left, default names ``FR, HR, FL, HL``):

* ``trot``: diagonal pairs FR + HL and FL + HR; offsets ``(0, 1/2, 1/2, 0)``;
* ``pace``: lateral pairs FR + HR and FL + HL; offsets ``(0, 0, 1/2, 1/2)``;
* ``bound``: fore pair FR + FL and hind pair HR + HL; offsets ``(0, 1/2, 0, 1/2)``;

with the default :math:`\alpha = 0.5` of eq. (4) and any :math:`\alpha \in [0.5, 1)` (assumption 8
excludes flight phases). The static walk of sec. 7 is the ``crawl``, the lateral-sequence walk
of quadrupeds: the footfalls follow the order HL, FL, HR, FR (each hind foot is followed by the fore
foot on the same side), a quarter period apart, i.e. offsets ``HL 0, FL 1/4, HR 1/2, FR 3/4``. Its
default duty factor is :math:`\alpha = 0.75`, the smallest one that keeps three legs on the floor
at every instant; any :math:`\alpha \in [0.75, 1)` is allowed.

Speed. A stance leg moves by the stride :math:`S` relative to the body during its stance time
:math:`\alpha T`, so the walking speed is :math:`V_G = S / (\alpha T)`, which is eq. (11),
:math:`V_G = 2S/T`, at :math:`\alpha = 0.5`. The stride :math:`S` is the paper's "relative stride to
the body" (sec. 5): the distance the foot travels relative to the body during a stance, not the
distance between consecutive footprints of one foot in the world (which is
:math:`V_G T = S/\alpha`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from types import MappingProxyType
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadruped_dyn.exceptions import InvalidInput, UnknownGait, UnknownLeg
from quadruped_dyn.validation import (
    array_in_range,
    finite_scalar_or_1d,
    positive_real,
    real_in_range,
)
from quadruped_dyn.validation import positive_array as _as_checked

__all__ = [
    "DEFAULT_LEGS",
    "GAITS",
    "LEG_ROLES",
    "PHASE_TOL",
    "Gait",
    "GaitPhase",
    "GaitRecord",
    "RollModel",
    "StabilityCriterion",
    "contact_schedule",
    "gait_record",
    "make_gait",
    "stride_for_speed",
    "walking_speed",
]

DEFAULT_LEGS: tuple[str, ...] = ("FR", "HR", "FL", "HL")
"""Default leg names, in the role order fore-right, hind-right, fore-left, hind-left."""

LEG_ROLES: tuple[str, ...] = ("fore-right", "hind-right", "fore-left", "hind-left")
"""The four leg roles; a gait record's per-leg values are in this order (role index 0-3)."""

PHASE_TOL: float = 1e-9
"""Samples closer than this many periods to a phase boundary are treated as exactly on it."""


class GaitPhase(NamedTuple):
    r"""Where each leg is in its step cycle at given times (the result of :meth:`Gait.phase`).

    Shapes are ``(N, L)`` for ``N`` times and ``L`` legs, or ``(L,)`` for a scalar time. Leg order
    is :attr:`Gait.legs`. The current phase of a leg started at ``start_time`` and lasts
    ``gait.stance_duration(T)`` (stance) or ``gait.swing_duration(T)`` (swing); the time since it
    started is ``s * duration``. Unpacks as ``stance, s, start_time = gait.phase(t, T)``.

    Attributes:
        stance: ``True`` where the leg is on the floor (stance), ``False`` in swing.
        s: Progress through the current stance or swing phase, in ``[0, 1)``: 0 at touch-down
            (stance) or lift-off (swing).
        start_time: Time at which the current phase began [s]: the touch-down time for a stance
            leg, the lift-off time for a swinging leg.
    """

    stance: NDArray[np.bool_]
    s: NDArray[np.float64]
    start_time: NDArray[np.float64]


def _check_period(period: float) -> float:
    return positive_real("period", period, unit="s")


def _check_times(t: ArrayLike) -> tuple[NDArray[np.float64], bool]:
    """Return the times as a 1-D float array and whether the input was a scalar."""
    arr = finite_scalar_or_1d("t", t, unit="s")
    return np.atleast_1d(arr), arr.ndim == 0


@dataclass(frozen=True)
class Gait:
    r"""A periodic gait: duty factor and per-leg touch-down phase offsets (sec. 3).

    Attributes:
        name: Gait name (``"trot"``, ``"pace"``, ``"bound"``, ``"crawl"`` or a custom one).
        duty_factor: Duty factor :math:`\alpha \in (0, 1)`: the fraction of the period each leg is
            on the floor.
        phase_offsets: Per leg, the phase in ``[0, 1)`` (fraction of the period) at which the leg
            touches down; same order as ``legs``.
        legs: Leg names, unique.

    Raises:
        InvalidInput: If ``duty_factor`` is not in ``(0, 1)``, an offset is not in ``[0, 1)``, the
            legs are not unique non-empty strings, or the lengths of ``phase_offsets`` and ``legs``
            differ.
    """

    name: str
    duty_factor: float
    phase_offsets: tuple[float, ...]
    legs: tuple[str, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidInput("name", f"must be a non-empty string, got {self.name!r}")
        alpha = real_in_range("duty_factor", self.duty_factor, 0.0, 1.0, low_open=True)
        legs = tuple(self.legs)
        if not legs or not all(isinstance(leg, str) and leg for leg in legs):
            raise InvalidInput(
                "legs", f"must be a non-empty tuple of non-empty strings, got {legs!r}"
            )
        if len(set(legs)) != len(legs):
            raise InvalidInput("legs", f"leg names must be unique, got {legs!r}")
        try:
            offsets = tuple(float(o) for o in self.phase_offsets)
        except (TypeError, ValueError):
            raise InvalidInput(
                "phase_offsets", f"must be numbers in [0, 1), got {self.phase_offsets!r}"
            ) from None
        if len(offsets) != len(legs):
            raise InvalidInput(
                "phase_offsets",
                f"needs one offset per leg ({len(legs)} legs {legs}), got {len(offsets)}",
            )
        for leg, o in zip(legs, offsets, strict=True):
            if not (0.0 <= o < 1.0):
                raise InvalidInput(
                    "phase_offsets", f"offset of leg {leg} must be in [0, 1), got {o!r}"
                )
        object.__setattr__(self, "duty_factor", alpha)
        object.__setattr__(self, "legs", legs)
        object.__setattr__(self, "phase_offsets", offsets)

    @property
    def n_legs(self) -> int:
        """Number of legs ``L``."""
        return len(self.legs)

    def leg_index(self, leg: str) -> int:
        """Index of a leg in :attr:`legs`.

        Args:
            leg: Leg name.

        Returns:
            The column of that leg in the arrays this gait returns.

        Raises:
            UnknownLeg: If the name is not one of :attr:`legs`.
        """
        try:
            return self.legs.index(leg)
        except ValueError:
            raise UnknownLeg(leg, self.legs) from None

    def stance_duration(self, period: float) -> float:
        r"""Stance time :math:`\alpha T` of every leg [s].

        Args:
            period: Walking period :math:`T` [s], > 0.

        Raises:
            InvalidInput: If the period is not positive and finite.
        """
        return self.duty_factor * _check_period(period)

    def swing_duration(self, period: float) -> float:
        r"""Swing time :math:`(1 - \alpha) T` of every leg [s]; eq. (7) at :math:`\alpha = 0.5`.

        Args:
            period: Walking period :math:`T` [s], > 0.

        Raises:
            InvalidInput: If the period is not positive and finite.
        """
        return (1.0 - self.duty_factor) * _check_period(period)

    def phase(self, t: ArrayLike, period: float) -> GaitPhase:
        r"""Stance flag, progress and start time of every leg's current phase.

        With :math:`c_i = t/T - \mathrm{offset}_i`, cycle index :math:`k = \lfloor c_i \rfloor`
        and phase :math:`\varphi = c_i - k`: stance if :math:`\varphi < \alpha`, with
        :math:`s = \varphi/\alpha` and start :math:`(k + \mathrm{offset}_i) T`; otherwise swing,
        with :math:`s = (\varphi - \alpha)/(1 - \alpha)` and start
        :math:`(k + \mathrm{offset}_i + \alpha) T`. A phase within :data:`PHASE_TOL` of a boundary
        is snapped onto it, and a sample on a boundary belongs to the phase that starts there (see
        the module docstring).

        Args:
            t: Time(s) [s], a scalar or shape (N,).
            period: Walking period :math:`T` [s], > 0.

        Returns:
            A :class:`GaitPhase` of arrays of shape (N, L), or (L,) for a scalar ``t``.

        Raises:
            InvalidInput: If ``t`` is not finite or not at most 1-D, or the period is not positive.
        """
        T = _check_period(period)
        times, scalar = _check_times(t)
        alpha = self.duty_factor
        offsets = np.asarray(self.phase_offsets)
        c = times[:, None] / T - offsets[None, :]
        k = np.floor(c)
        phi = c - k
        wrap = phi > 1.0 - PHASE_TOL  # just before the next touch-down: it is that touch-down
        k = np.where(wrap, k + 1.0, k)
        phi = np.where(wrap | (phi < PHASE_TOL), 0.0, phi)
        phi = np.where(np.abs(phi - alpha) < PHASE_TOL, alpha, phi)
        stance = phi < alpha
        s = np.where(stance, phi / alpha, (phi - alpha) / (1.0 - alpha))
        start = np.where(stance, (k + offsets) * T, (k + offsets + alpha) * T)
        if scalar:
            return GaitPhase(stance[0], s[0], start[0])
        return GaitPhase(stance, s, start)

    def in_stance(self, t: ArrayLike, period: float) -> NDArray[np.bool_]:
        """Stance flags of the legs at the given times.

        Args:
            t: Time(s) [s], a scalar or shape (N,).
            period: Walking period [s], > 0.

        Returns:
            Boolean array of shape (N, L) (or (L,) for a scalar ``t``), ``True`` where a leg is on
            the floor, columns in the order of :attr:`legs`.

        Raises:
            InvalidInput: If ``t`` is not finite or not at most 1-D, or the period is not positive.
        """
        return self.phase(t, period).stance


class RollModel(StrEnum):
    r"""The roll or balance motion the planner (:mod:`planners.wholebody`) gives a gait.

    * ``LATERAL_PENDULUM``: the support legs of each lateral pair tilt about the line through their
      soles as link 1 of App. B's pendulum, :math:`\xi_1(t)` the exact steady solution of eq. (8),
      and the body sways with them (pace).
    * ``DIAGONAL_PENDULUM``: the inverted pendulum about the diagonal support line is kept upright
      (:math:`\theta = 0`): the symmetric body's centre of mass stays on that line at every stride,
      so no roll is planned and the pendulum sets only the stability limit (trot).
    * ``PITCH_PENDULUM``: the pendulum about the fore (hind) support line is kept upright (bound):
      with point feet a fore-aft sway of the body cancels the moment about that line; with soles
      nothing is planned (the body moves level; the pendulum sets only the stability limit).
    * ``TRIANGLE_SWAY``: with point feet and ``roll="shift"``, the body shifts horizontally so that
      the centre of pressure lies inside every support triangle (:mod:`planners.shift`); otherwise
      level (crawl: three legs are always down).
    * ``NONE``: no roll or balance motion; the body moves level at constant speed.

    With point feet the planner cancels the moment about every two-foot support line by a sway of
    the base (:func:`planners.wholebody.line_moment`) for the three pendulum models: lateral (y)
    for the diagonal and lateral lines, fore-aft (x) for bound's lateral lines. The pendulum models
    need support pairs of their kind (lateral, diagonal, fore/hind); ``TRIANGLE_SWAY`` needs three
    legs on the floor at every instant.
    """

    LATERAL_PENDULUM = "lateral_pendulum"
    DIAGONAL_PENDULUM = "diagonal_pendulum"
    PITCH_PENDULUM = "pitch_pendulum"
    TRIANGLE_SWAY = "triangle_sway"
    NONE = "none"


class StabilityCriterion(StrEnum):
    r"""What bounds a gait's period for stability (sec. 4); evaluated by the analysis layer.

    * ``LATERAL_PENDULUM``: App. B's roll pendulum of a lateral support pair, eq. (8); the period
      is bounded by eq. (10), :math:`T < \sqrt{32\xi_{1limit}/b}` (exact form also given) (pace).
    * ``DIAGONAL_PENDULUM``: the inverted pendulum about the diagonal support line of sec. 4.2,
      calibrated on :math:`T_{max}(S = 0)`; stride dependent (trot).
    * ``PITCH_PENDULUM``: the same double inverted pendulum as App. B in the pitch plane, about the
      fore (or hind) support line: link 1 the pair's legs below the hip pitch axes, link 2 the rest
      with its centre of mass the fore-hind half distance behind (ahead of) the hip pitch axis;
      eq. (10) with the pitch ``b`` (bound).
    * ``STATIC_MARGIN``: a static walk (sec. 1): the ground projection of the centre of mass must
      stay inside the support polygon, i.e. the static stability margin over the cycle is > 0. It
      does not depend on the period (crawl).

    Each pendulum criterion needs the record's support pairs to be of its kind (lateral, diagonal,
    fore/hind); ``STATIC_MARGIN`` needs at least three legs on the floor at every instant.
    """

    LATERAL_PENDULUM = "lateral_pendulum"
    DIAGONAL_PENDULUM = "diagonal_pendulum"
    PITCH_PENDULUM = "pitch_pendulum"
    STATIC_MARGIN = "static_margin"


# The support pairs (role indices, see LEG_ROLES) each pendulum criterion swings about.
_PENDULUM_PAIRS: dict[StabilityCriterion, frozenset[tuple[int, int]]] = {
    StabilityCriterion.LATERAL_PENDULUM: frozenset({(0, 1), (2, 3)}),
    StabilityCriterion.DIAGONAL_PENDULUM: frozenset({(0, 3), (1, 2)}),
    StabilityCriterion.PITCH_PENDULUM: frozenset({(0, 2), (1, 3)}),
}

# The support pairs each planned roll model swings about.
_ROLL_PAIRS: dict[RollModel, frozenset[tuple[int, int]]] = {
    RollModel.LATERAL_PENDULUM: _PENDULUM_PAIRS[StabilityCriterion.LATERAL_PENDULUM],
    RollModel.DIAGONAL_PENDULUM: _PENDULUM_PAIRS[StabilityCriterion.DIAGONAL_PENDULUM],
    RollModel.PITCH_PENDULUM: _PENDULUM_PAIRS[StabilityCriterion.PITCH_PENDULUM],
}


@dataclass(frozen=True)
class GaitRecord:
    r"""Everything the project knows about one named gait; one entry of :data:`GAITS`.

    Attributes:
        name: Registry name, lower case (``"trot"``).
        summary: One line: which legs move together, or the footfall sequence.
        phase_offsets: Touch-down phase of each leg role, fractions of the period in ``[0, 1)``,
            in the order of :data:`LEG_ROLES` (fore-right, hind-right, fore-left, hind-left).
        duty_factor: Default duty factor :math:`\alpha` (eq. 4: 0.5 for the pair gaits).
        duty_factor_range: Allowed :math:`\alpha`, the half-open interval ``[low, high)``; at
            ``low`` every instant still has a leg on the floor (assumption 8: no flight).
        roll_model: The roll or balance motion the planner gives the gait.
        stability: The criterion that bounds the period, or None when the gait has none.
        no_stability_reason: One line saying why ``stability`` is None (``""`` otherwise).

    Raises:
        InvalidInput: If a field is out of range, the schedule has a flight phase at ``low``,
            the criterion or the roll model does not fit the schedule (docstrings of
            :class:`StabilityCriterion` and :class:`RollModel`), or ``stability`` and
            ``no_stability_reason`` are both given or both missing.
    """

    name: str
    summary: str
    phase_offsets: tuple[float, float, float, float]
    duty_factor: float
    duty_factor_range: tuple[float, float]
    roll_model: RollModel
    stability: StabilityCriterion | None
    no_stability_reason: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or self.name != self.name.lower():
            raise InvalidInput("name", f"must be a non-empty lower-case string, got {self.name!r}")
        offsets = tuple(float(o) for o in self.phase_offsets)
        if len(offsets) != len(LEG_ROLES) or not all(0.0 <= o < 1.0 for o in offsets):
            raise InvalidInput(
                "phase_offsets", f"need 4 offsets in [0, 1) (roles {LEG_ROLES}), got {offsets!r}"
            )
        lo, hi = (float(x) for x in self.duty_factor_range)
        if not (0.0 < lo <= float(self.duty_factor) < hi <= 1.0):
            raise InvalidInput(
                "duty_factor",
                f"{self.name}: need 0 < low <= default < high <= 1, got default "
                f"{self.duty_factor!r} and range {self.duty_factor_range!r}",
            )
        object.__setattr__(self, "phase_offsets", offsets)
        object.__setattr__(self, "duty_factor", float(self.duty_factor))
        object.__setattr__(self, "duty_factor_range", (lo, hi))
        object.__setattr__(self, "roll_model", RollModel(self.roll_model))
        if (self.stability is None) == (not self.no_stability_reason):
            raise InvalidInput(
                "stability",
                f"{self.name}: give a stability criterion or a one-line no_stability_reason "
                "(exactly one of them)",
            )
        roll_pairs = _ROLL_PAIRS.get(self.roll_model)
        if roll_pairs is not None and set(self.support_pairs or ()) != roll_pairs:
            raise InvalidInput(
                "roll_model",
                f"{self.name}: {self.roll_model} needs the support pairs {sorted(roll_pairs)}, "
                f"the schedule has {self.support_pairs}",
            )
        fewest = min(len(legs) for _, legs in self.stance_sets(lo))
        if fewest == 0:
            raise InvalidInput(
                "duty_factor_range", f"{self.name} has a flight phase at duty factor {lo}"
            )
        if self.roll_model is RollModel.TRIANGLE_SWAY and fewest < 3:
            raise InvalidInput(
                "roll_model",
                f"{self.name}: {self.roll_model} needs three legs on the floor at every instant, "
                f"the schedule has {fewest} at duty factor {lo}",
            )
        if self.stability is None:
            return
        object.__setattr__(self, "stability", StabilityCriterion(self.stability))
        if self.stability in _PENDULUM_PAIRS:
            pairs = self.support_pairs
            if pairs is None or set(pairs) != _PENDULUM_PAIRS[self.stability]:
                raise InvalidInput(
                    "stability",
                    f"{self.name}: {self.stability} needs the support pairs "
                    f"{sorted(_PENDULUM_PAIRS[self.stability])}, the schedule has {pairs}",
                )
        elif fewest < 3:
            raise InvalidInput(
                "stability",
                f"{self.name}: {self.stability} needs three legs on the floor at every instant, "
                f"the schedule has {fewest} at duty factor {lo}",
            )

    @property
    def support_pairs(self) -> tuple[tuple[int, int], tuple[int, int]] | None:
        r"""The two pairs of legs that touch down together, as role indices, in touch-down order.

        ``((0, 3), (1, 2))`` for trot (fore-right + hind-left, then hind-right + fore-left); None
        when the legs are not used in two pairs (crawl). At :math:`\alpha = 0.5` each pair is the
        whole support of its half period.
        """
        groups: dict[float, list[int]] = {}
        for role, offset in enumerate(self.phase_offsets):
            groups.setdefault(offset, []).append(role)
        if len(groups) != 2 or any(len(g) != 2 for g in groups.values()):
            return None
        first, second = (tuple(groups[o]) for o in sorted(groups))
        return first, second  # type: ignore[return-value]

    def stance_sets(self, duty_factor: float | None = None) -> tuple[tuple[float, frozenset], ...]:
        r"""The successive sets of legs on the floor over one period.

        Args:
            duty_factor: :math:`\alpha`; default the record's.

        Returns:
            One ``(start_phase, roles)`` per phase of constant support, in the order of their
            start phases in ``[0, 1)`` (fractions of the period) with the frozenset of the role
            indices (:data:`LEG_ROLES`) on the floor. A support that spans phase 0 is listed
            once, with its own start phase.

        Raises:
            InvalidInput: If the duty factor is not in ``(0, 1)``.
        """
        alpha = (
            self.duty_factor
            if duty_factor is None
            else real_in_range("duty_factor", duty_factor, 0.0, 1.0, low_open=True)
        )
        edges = sorted({0.0, *self.phase_offsets, *((o + alpha) % 1.0 for o in self.phase_offsets)})
        out: list[tuple[float, frozenset]] = []
        for start, end in zip(edges, [*edges[1:], 1.0], strict=True):
            if end - start <= PHASE_TOL:
                continue
            mid = 0.5 * (start + end)
            down = frozenset(r for r, o in enumerate(self.phase_offsets) if (mid - o) % 1.0 < alpha)
            if out and out[-1][1] == down:
                continue
            out.append((start, down))
        if len(out) > 1 and out[0][1] == out[-1][1]:
            out.pop(0)  # the support at phase 0 began before it: listed once, with its start
        return tuple(out)

    def pair(self, index: int) -> tuple[int, int]:
        """Support pair ``index`` (0: the first to touch down, 1: the other), role indices.

        Args:
            index: 0 or 1.

        Raises:
            InvalidInput: If the gait does not use its legs in pairs, or the index is not 0 or 1.
        """
        pairs = self.support_pairs
        if pairs is None:
            raise InvalidInput("gait", f"{self.name} does not use its legs in pairs")
        if index not in (0, 1):
            raise InvalidInput("index", f"{index!r}; a pair gait has pairs 0 and 1")
        return pairs[index]

    def check_duty_factor(self, duty_factor: float | None) -> float:
        r"""The duty factor to use: the record's default, or a given one checked against the range.

        Args:
            duty_factor: :math:`\alpha`, or None for the default.

        Raises:
            InvalidInput: If it is not a number or lies outside :attr:`duty_factor_range`.
        """
        if duty_factor is None:
            return self.duty_factor
        try:
            alpha = float(duty_factor)
        except (TypeError, ValueError):
            raise InvalidInput("duty_factor", f"must be a number, got {duty_factor!r}") from None
        lo, hi = self.duty_factor_range
        if not (lo <= alpha < hi):
            raise InvalidInput(
                "duty_factor",
                f"{self.name} needs a duty factor in [{lo:g}, {hi:g}), got {duty_factor!r}",
            )
        return alpha

    def gait(
        self, *, duty_factor: float | None = None, legs: tuple[str, ...] = DEFAULT_LEGS
    ) -> Gait:
        r"""The schedule of this gait for four legs.

        Args:
            duty_factor: :math:`\alpha` in :attr:`duty_factor_range`; default the record's.
            legs: Four unique leg names in the role order of :data:`LEG_ROLES`.

        Raises:
            InvalidInput: If ``legs`` is not four unique names or the duty factor is out of range.
        """
        legs = tuple(legs)
        if len(legs) != len(LEG_ROLES):
            raise InvalidInput(
                "legs",
                "need 4 names (fore-right, hind-right, fore-left, hind-left), "
                f"got {len(legs)}: {legs!r}",
            )
        alpha = self.check_duty_factor(duty_factor)
        return Gait(name=self.name, duty_factor=alpha, phase_offsets=self.phase_offsets, legs=legs)


def _registry(*records: GaitRecord) -> Mapping[str, GaitRecord]:
    names = [r.name for r in records]
    if len(set(names)) != len(names):
        raise InvalidInput("GAITS", f"gait names must be unique, got {names}")
    return MappingProxyType({r.name: r for r in sorted(records, key=lambda r: r.name)})


GAITS: Mapping[str, GaitRecord] = _registry(
    GaitRecord(
        name="trot",
        summary="diagonal pairs move together: FR + HL, then FL + HR",
        phase_offsets=(0.0, 0.5, 0.5, 0.0),
        duty_factor=0.5,
        duty_factor_range=(0.5, 1.0),
        roll_model=RollModel.DIAGONAL_PENDULUM,
        stability=StabilityCriterion.DIAGONAL_PENDULUM,
    ),
    GaitRecord(
        name="pace",
        summary="lateral pairs move together: FR + HR, then FL + HL",
        phase_offsets=(0.0, 0.0, 0.5, 0.5),
        duty_factor=0.5,
        duty_factor_range=(0.5, 1.0),
        roll_model=RollModel.LATERAL_PENDULUM,
        stability=StabilityCriterion.LATERAL_PENDULUM,
    ),
    GaitRecord(
        name="bound",
        summary="the fore pair FR + FL, then the hind pair HR + HL",
        phase_offsets=(0.0, 0.5, 0.0, 0.5),
        duty_factor=0.5,
        duty_factor_range=(0.5, 1.0),
        roll_model=RollModel.PITCH_PENDULUM,
        stability=StabilityCriterion.PITCH_PENDULUM,
    ),
    GaitRecord(
        name="crawl",
        summary="static lateral-sequence walk: footfalls HL, FL, HR, FR a quarter period apart",
        # touch-down phases HL 0, FL 1/4, HR 1/2, FR 3/4, in the role order FR, HR, FL, HL
        phase_offsets=(0.75, 0.5, 0.25, 0.0),
        duty_factor=0.75,
        duty_factor_range=(0.75, 1.0),
        roll_model=RollModel.TRIANGLE_SWAY,
        stability=StabilityCriterion.STATIC_MARGIN,
    ),
)
"""The named gaits, name -> :class:`GaitRecord`, sorted by name (read only)."""


def gait_record(name: str) -> GaitRecord:
    """The record of a named gait.

    Args:
        name: A name of :data:`GAITS`, case-insensitive.

    Raises:
        UnknownGait: If the name is not registered (the message lists the valid names).
    """
    key = name.lower() if isinstance(name, str) else ""
    if key not in GAITS:
        raise UnknownGait(str(name), GAITS)
    return GAITS[key]


def make_gait(
    name: str,
    *,
    duty_factor: float | None = None,
    legs: tuple[str, ...] = DEFAULT_LEGS,
) -> Gait:
    r"""Build one of the named gaits of :data:`GAITS` (sec. 3.1, eq. 4; crawl of sec. 7).

    Args:
        name: A registered name (``"trot"``, ``"pace"``, ``"bound"``, ``"crawl"``),
            case-insensitive.
        duty_factor: Duty factor :math:`\alpha`; default and allowed range from the gait's record
            (0.5 in :math:`[0.5, 1)` for trot, pace and bound, eq. 4; 0.75 in :math:`[0.75, 1)` for
            crawl).
        legs: Four unique leg names in the role order fore-right, hind-right, fore-left, hind-left.

    Returns:
        The gait, with the record's touch-down offsets.

    Raises:
        UnknownGait: If ``name`` is not one of :data:`GAITS`.
        InvalidInput: If ``duty_factor`` is outside the gait's range or ``legs`` is not four unique
            names.
    """
    return gait_record(name).gait(duty_factor=duty_factor, legs=legs)


def contact_schedule(gait: Gait, period: float, times: ArrayLike) -> NDArray[np.bool_]:
    """Contact (stance) flags of every leg at the sample times.

    Args:
        gait: The gait.
        period: Walking period [s], > 0.
        times: Sample times [s], shape (N,).

    Returns:
        Boolean array of shape (N, L), ``True`` where the leg is on the floor, columns in the order
        of ``gait.legs``. Boundary samples follow :meth:`Gait.phase`.

    Raises:
        InvalidInput: If ``times`` is not a finite 1-D array or the period is not positive.
    """
    arr = np.asarray(times, dtype=float)
    if arr.ndim != 1:
        raise InvalidInput(
            "times", f"must be a 1-D array of sample times [s], got shape {arr.shape}"
        )
    return gait.in_stance(arr, period)


def _check_duty(duty_factor: ArrayLike) -> NDArray[np.float64]:
    return array_in_range("duty_factor", duty_factor, 0.0, 1.0, low_open=True)


def _scalar_or_array(arr: NDArray[np.float64]) -> float | NDArray[np.float64]:
    return float(arr) if arr.ndim == 0 else arr


def walking_speed(
    stride: ArrayLike, period: ArrayLike, duty_factor: ArrayLike = 0.5
) -> float | NDArray[np.float64]:
    r"""Walking speed :math:`V_G = S/(\alpha T)`, eq. (11) generalised to any duty factor.

    At :math:`\alpha = 0.5` this is eq. (11), :math:`V_G = 2S/T`.

    Args:
        stride: Stride :math:`S` [m], >= 0: the paper's relative stride to the body (sec. 5), the
            distance a stance foot moves relative to the body during one stance.
        period: Period :math:`T` [s], > 0.
        duty_factor: Duty factor :math:`\alpha \in (0, 1)`.

    Returns:
        Speed [m/s]; a float for scalar inputs, else an array of the broadcast shape.

    Raises:
        InvalidInput: If an input is not finite or out of range.
    """
    S = _as_checked("stride", stride, allow_zero=True)
    T = _as_checked("period", period, allow_zero=False)
    alpha = _check_duty(duty_factor)
    return _scalar_or_array(S / (alpha * T))


def stride_for_speed(
    speed: ArrayLike, period: ArrayLike, duty_factor: ArrayLike = 0.5
) -> float | NDArray[np.float64]:
    r"""Stride for a speed, the inverse of :func:`walking_speed`: :math:`S = V_G \alpha T` (eq. 11).

    Args:
        speed: Walking speed :math:`V_G` [m/s], >= 0.
        period: Period :math:`T` [s], > 0.
        duty_factor: Duty factor :math:`\alpha \in (0, 1)`.

    Returns:
        The relative stride to the body :math:`S` [m]; a float for scalar inputs, else an array.

    Raises:
        InvalidInput: If an input is not finite or out of range.
    """
    V = _as_checked("speed", speed, allow_zero=True)
    T = _as_checked("period", period, allow_zero=False)
    alpha = _check_duty(duty_factor)
    return _scalar_or_array(V * alpha * T)
