r"""Roll-motion pendulum models of the dynamic walk (paper sec. 3.2, 4, App. B; sec. 5, App. C).

The paper plans the roll motion of a walking quadruped with inverted pendulums that have no
actuator at the ankles of the supporting legs (sec. 3.2). The symbols are the paper's: ``a``,
``b``, ``J`` of eq. (45), the support-leg angle ``xi1`` and the body angle ``xi2`` of App. B, the
period ``T`` and the support time ``T0 = T / 2`` (eq. 7, duty factor alpha = 0.5, eq. 4), the
stride ``S``.

**Pace** (sec. 4.3, App. B). A lateral pair of support legs is link 1 of a double inverted
pendulum in the roll plane, pivoting about the line through the two soles; link 2, the body with
the swinging legs, hangs from the hip roll axis. With the body angle held at
:math:`\xi_2 = 3\pi/2` (eq. 42 with :math:`\xi_{2max} = 0`) eq. (41) reduces to

.. math:: \ddot\xi_1 = a\,\xi_1 - b, \qquad J = J_1 + m_1 p_1^2 + m_2 l_1^2, \quad
          a = \frac{(m_1 p_1 + m_2 l_1) g}{J}, \quad b = \frac{m_2 p_2 g}{J}
          \qquad \text{(eq. 8, 44, 45)}

:math:`\xi_1 > 0` tilts the support legs away from the CoM of link 2 (outwards). Its exact
solution is :math:`\xi_1(t) = b/a + (\xi_1(0) - b/a)\cosh\sqrt a t + \dot\xi_1(0)/\sqrt a
\,\sinh\sqrt a t`. The steady walk (eq. 5-7) asks :math:`\xi_1(0) = -\xi_1(T_0)` and
:math:`\dot\xi_1(0) = -\dot\xi_1(T_0)`; the only solution is symmetric about :math:`T_0/2`:

.. math:: \xi_1(t) = \frac{b}{a}\Bigl(1 - \frac{\cosh\sqrt a (t - T_0/2)}{\cosh(\sqrt a T_0/2)}
          \Bigr), \qquad \xi_1(0) = 0, \quad
          \dot\xi_1(0) = \frac{b}{\sqrt a}\tanh\frac{\sqrt a T}{4},

so :math:`\xi_{1max} = \xi_1(T_0/2) = (b/a)(1 - 1/\cosh(\sqrt a T/4))`, always below the saddle
:math:`b/a` (eq. 9). Dropping the term :math:`a\xi_1` ("b dominant", sec. 4.3) leaves
:math:`\ddot\xi_1 = -b`: a parabola with :math:`\xi_1(0) = 0`, :math:`\dot\xi_1(0) = bT_0/2`
and :math:`\xi_{1max} = bT_0^2/8 = bT^2/32`, hence eq. (10), :math:`T < \sqrt{32\xi_{1limit}/b}`.
It is the limit :math:`\sqrt a T \to 0` of the exact result; since
:math:`1 - 1/\cosh x < x^2/2`, the exact :math:`T_{max}` is always the larger one.

**Bound** (sec. 3.1, the paper's third basic gait; not analysed there). With the fore pair on
the floor the robot pitches about the line through the two fore soles, exactly as pace rolls
about its lateral support line: link 1 is the two support legs below their hip **pitch** joints,
link 2 the body with the hind legs, held level by the hip pitch torques, its centre of mass the
fore-hind half distance :math:`p_2` behind the fore hip pitch axis. Eq. (41)-(45) hold with the
pitch inertia :math:`J_1` about the support line and that :math:`p_2`: the same
:class:`PacePendulum`, built by :func:`bound_pendulum_parameters`, and the same steady solution
and eq. (10). The hind pair is the mirror image (link 2 ahead of its hips). The stride enters
linearly: the support legs sweep from :math:`-\sigma` to :math:`\sigma = S/(2 l_1)` while the body
passes over the feet, the solution of eq. (8) with those end angles is the steady pace solution
plus :math:`\sigma\sinh\sqrt a (t - T_0/2)/\sinh(\sqrt a T_0/2)`, and the hind phase of a
fore-hind symmetric robot is the fore phase reversed in time, which makes the body's velocity
continuous at every change of support; the gravity-driven excursion beyond the stride's sweep is
therefore the pace :math:`\xi_{1max}(T)` with the pitch ``a``, ``b`` at every stride. Holding link 2
level takes the hip pitch torque :math:`m_2 p_2 g` (eq. 41, second row, at :math:`\xi_1 = 0`),
which with the long :math:`p_2` is why "bound needs large power actuators at the pitch hip
joints" (sec. 3.1).

**Trot** (sec. 4.2). :class:`TrotPendulum` is the inverted pendulum about the diagonal support
line (two diagonal soles). The hip roll joints are locked, as in the paper's trot experiments,
so the whole robot tilts rigidly about that line: :math:`\ddot\theta = a\theta` with
:math:`a = m g h / J`. Released at rest from the initial angle :math:`\theta_0`, the angle grows
to :math:`\theta_0\cosh(\sqrt a T_0)` by the end of the support phase. The initial angle
(small-angle, offset over height) is

.. math:: \theta_0(S) = \frac{r + |d_0| + |n_x| S / 2}{h},

where :math:`n` is the horizontal unit normal of the support line, :math:`d_0` the CoM's offset
from the line at :math:`S = 0`, and :math:`|n_x| S/2` the extra offset when both diagonal feet
are displaced by :math:`\pm S/2` along x (at touch-down and lift-off). :math:`r = h_x|n_x| +
h_y|n_y|` is the half width of a sole across the line: with no ankle actuator the centre of
pressure is not controlled and may lie anywhere in the soles, so the pivot line is uncertain by
:math:`r` (assumed; it is what keeps :math:`T_{max}` finite at :math:`S = 0`, where the
symmetric robot's CoM is on the line). The one tolerance parameter, the limit angle
:math:`\theta_{limit}`, is calibrated by :meth:`TrotPendulum.calibrate` to :math:`T_{max}` at
:math:`S = 0` (paper: 0.8 s) and then predicts :math:`T_{max}(S)` by
:math:`\theta_0(S)\cosh(\sqrt a T_{max}/2) = \theta_{limit}` (paper: 0.6 s at 6 cm).

**Swing leg** (sec. 5, App. C). :func:`swing_leg_inertia` is the moment of inertia ``J`` of a
swinging leg about its hip pitch axis (eq. 12).

Every physical parameter is computed with Pinocchio from a model and a configuration
(centre of mass, composite rigid-body inertias of ``crba``, frame placements); nothing is read
from the robot's parameter file. The models may have a paper base (composite PX, PY, PZ, RX, RY),
a free flyer or a fixed base: all lengths are measured from the support soles, so the base pose
does not matter as long as the support soles are level.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from quadruped_dyn.exceptions import InvalidInput, UnknownFrame, UnknownLeg
from quadruped_dyn.validation import finite_real as _finite
from quadruped_dyn.validation import finite_scalar_or_1d
from quadruped_dyn.validation import positive_real as _positive

__all__ = [
    "PACE_XI1_LIMIT_PAPER",
    "PacePendulum",
    "RollTrajectory",
    "TROT_T_MAX_S0_PAPER",
    "TrotPendulum",
    "bound_pendulum_parameters",
    "pace_pendulum_parameters",
    "swing_leg_inertia",
    "trot_pendulum_parameters",
]

PACE_XI1_LIMIT_PAPER = math.radians(10.0)
"""Limit angle of the support legs in pace, xi1limit = 10 deg [rad] (paper sec. 4.3, experiment)."""

TROT_T_MAX_S0_PAPER = 0.8
"""Maximum period of trot at stride S = 0 [s] (paper sec. 4.2, experiment)."""

_LEVEL_TOLERANCE = 1e-6  # [m] support soles (and hips) must be level to this


# ---- small validation helpers -------------------------------------------------------------------


def _times(name: str, t) -> np.ndarray:
    return np.atleast_1d(finite_scalar_or_1d(name, t, unit="s"))


def _readonly(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    out = []
    for a in arrays:
        a = np.array(a, dtype=float)
        a.setflags(write=False)
        out.append(a)
    return tuple(out)


def _as_model(model: pin.Model | object) -> pin.Model:
    """A ``pin.Model``, or the ``.model`` of a robot object."""
    inner = model if isinstance(model, pin.Model) else getattr(model, "model", None)
    if not isinstance(inner, pin.Model):
        raise InvalidInput(
            "model", f"expected a pinocchio.Model or an object with .model: {model!r}"
        )
    return inner


def _configuration(model: pin.Model, q: ArrayLike | None) -> np.ndarray:
    if q is None:
        return pin.neutral(model)
    arr = np.asarray(q, dtype=float)
    if arr.shape != (model.nq,):
        raise InvalidInput("q", f"shape {arr.shape}; expected ({model.nq},) (model.nq)")
    if not np.all(np.isfinite(arr)):
        raise InvalidInput("q", "contains NaN or inf")
    return arr


def _available_legs(model: pin.Model, pattern: str) -> list[str]:
    regex = re.compile("^" + re.escape(pattern).replace(re.escape("{leg}"), "(.+)") + "$")
    return [m.group(1) for name in model.names if (m := regex.match(name))]


def _joint_id(model: pin.Model, leg: str, pattern: str) -> int:
    name = pattern.format(leg=leg)
    if not model.existJointName(name):
        raise UnknownLeg(leg, _available_legs(model, pattern))
    return model.getJointId(name)


def _frame_id(model: pin.Model, leg: str, pattern: str) -> int:
    name = pattern.format(leg=leg)
    if not model.existFrame(name):
        raise UnknownFrame(name, [f.name for f in model.frames])
    return model.getFrameId(name)


def _leg_pair(support_legs: Sequence[str]) -> tuple[str, str]:
    legs = tuple(support_legs) if not isinstance(support_legs, str) else (support_legs,)
    if len(legs) != 2 or legs[0] == legs[1] or not all(isinstance(x, str) for x in legs):
        raise InvalidInput("support_legs", f"{support_legs!r}; expected two different leg names")
    return legs


def _gravity(model: pin.Model) -> float:
    g = -float(model.gravity.linear[2])
    if not g > 0.0:
        raise InvalidInput("model.gravity", f"{model.gravity.linear}; gravity must point down -z")
    return g


def _total_inertia(model: pin.Model, data: pin.Data) -> pin.Inertia:
    """Spatial inertia of the whole robot in the world frame (after forward kinematics)."""
    total = pin.Inertia.Zero()
    for i in range(model.njoints):  # joint 0 holds the bodies fixed to the world (fixed base)
        total = total + data.oMi[i].act(model.inertias[i])
    return total


def _level_line(p_a: np.ndarray, p_b: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Unit direction u of the horizontal line through two points, and its horizontal normal."""
    if abs(p_b[2] - p_a[2]) > _LEVEL_TOLERANCE:
        raise InvalidInput(
            "q",
            f"the {what} are not level: heights {p_a[2]:.6g} m and {p_b[2]:.6g} m differ by more "
            f"than {_LEVEL_TOLERANCE:g} m",
        )
    u = np.array([p_b[0] - p_a[0], p_b[1] - p_a[1], 0.0])
    length = np.linalg.norm(u)
    if length < 1e-9:
        raise InvalidInput("support_legs", f"the {what} coincide; they define no line")
    u /= length
    n = np.cross([0.0, 0.0, 1.0], u)
    return u, n


def _inertia_about_line(Y: pin.Inertia, point: np.ndarray, u: np.ndarray) -> float:
    """Moment of inertia [kg m^2] of Y about the line through ``point`` along unit ``u``."""
    r = Y.lever - point
    r_perp = r - (r @ u) * u
    return float(u @ Y.inertia @ u + Y.mass * (r_perp @ r_perp))


# ---- trajectories -------------------------------------------------------------------------------


@dataclass(frozen=True)
class RollTrajectory:
    """Samples of a roll angle and its derivatives (read-only arrays).

    Attributes:
        t: Time [s], shape (N,).
        xi1: Angle [rad], shape (N,).
        xi1_dot: Angular velocity [rad/s], shape (N,).
        xi1_ddot: Angular acceleration [rad/s^2], shape (N,).
    """

    t: np.ndarray
    xi1: np.ndarray
    xi1_dot: np.ndarray
    xi1_ddot: np.ndarray


# ---- pace: the double inverted pendulum of App. B -----------------------------------------------


@dataclass(frozen=True)
class PacePendulum:
    r"""The roll pendulum of pace, eq. (8), (41)-(45), with its physical parts.

    Build it with :func:`pace_pendulum_parameters` (from a Pinocchio model) or
    :meth:`from_parts`. The constructor checks that ``J``, ``a``, ``b`` agree with the parts by
    eq. (45). The same pendulum in the pitch plane is bound's (:func:`bound_pendulum_parameters`):
    there "roll" below reads "pitch", the hip roll axis is the support pair's hip pitch axis and
    ``p2`` the distance along the walking direction.

    Attributes:
        J: :math:`J = J_1 + m_1 p_1^2 + m_2 l_1^2` [kg m^2], eq. (45).
        a: :math:`(m_1 p_1 + m_2 l_1) g / J` [1/s^2], eq. (45).
        b: :math:`m_2 p_2 g / J` [1/s^2], eq. (45).
        m1: Mass of link 1, the support legs below the hip roll joints [kg].
        p1: Height of link 1's CoM above the pivot line [m].
        l1: Height of the hip roll axis above the pivot line [m].
        J1: Roll inertia of link 1 about its own CoM, about an axis parallel to the pivot line
            [kg m^2].
        m2: Mass of link 2, the body plus the swinging legs [kg].
        p2: Horizontal distance from the support legs' hip roll axis to link 2's CoM,
            perpendicular to that axis (roll plane) [m].
        g: Gravitational acceleration [m/s^2].
        h2: Height of link 2's CoM above the hip roll axis [m]; App. B assumes 0 (link 2
            horizontal from the hip at :math:`\xi_2 = 3\pi/2`). Diagnostic only: not used in
            ``J``, ``a``, ``b``.
        support_legs: Names of the two support legs, e.g. ``("FR", "HR")`` (empty if built
            from parts).
    """

    J: float
    a: float
    b: float
    m1: float
    p1: float
    l1: float
    J1: float
    m2: float
    p2: float
    g: float = 9.81
    h2: float = 0.0
    support_legs: tuple[str, ...] = ()

    def __post_init__(self):
        for name in ("J", "a", "m1", "l1", "m2", "g"):
            _positive(name, getattr(self, name))
        for name in ("b", "J1", "p2"):
            _positive(name, getattr(self, name), allow_zero=True)
        for name in ("p1", "h2"):
            _finite(name, getattr(self, name))
        J, a, b = _eq45(self.m1, self.p1, self.l1, self.J1, self.m2, self.p2, self.g)
        for name, given, expected in (("J", self.J, J), ("a", self.a, a), ("b", self.b, b)):
            if not math.isclose(given, expected, rel_tol=1e-9, abs_tol=1e-12):
                raise InvalidInput(name, f"{given!r} disagrees with eq. (45): {expected!r}")

    @classmethod
    def from_parts(
        cls,
        *,
        m1: float,
        p1: float,
        l1: float,
        J1: float,
        m2: float,
        p2: float,
        g: float = 9.81,
        h2: float = 0.0,
        support_legs: tuple[str, ...] = (),
    ) -> PacePendulum:
        r"""The pendulum from its physical parts, ``J``, ``a``, ``b`` by eq. (45).

        Args:
            m1: Mass of link 1 (support legs) [kg].
            p1: Height of link 1's CoM above the pivot line [m].
            l1: Height of the hip roll axis above the pivot line [m].
            J1: Roll inertia of link 1 about its CoM [kg m^2].
            m2: Mass of link 2 (body and swinging legs) [kg].
            p2: Horizontal distance from the hip roll axis to link 2's CoM [m].
            g: Gravitational acceleration [m/s^2].
            h2: Height of link 2's CoM above the hip roll axis [m] (diagnostic).
            support_legs: Names of the support legs.

        Raises:
            InvalidInput: If a part is non-finite or out of range (masses, l1, g > 0; J1, p2 >= 0).
        """
        vals = {"m1": m1, "l1": l1, "m2": m2, "g": g}
        vals = {k: _positive(k, v) for k, v in vals.items()}
        J1 = _positive("J1", J1, allow_zero=True)
        p2 = _positive("p2", p2, allow_zero=True)
        p1 = _finite("p1", p1)
        J, a, b = _eq45(vals["m1"], p1, vals["l1"], J1, vals["m2"], p2, vals["g"])
        return cls(
            J=J,
            a=a,
            b=b,
            m1=vals["m1"],
            p1=p1,
            l1=vals["l1"],
            J1=J1,
            m2=vals["m2"],
            p2=p2,
            g=vals["g"],
            h2=_finite("h2", h2),
            support_legs=tuple(support_legs),
        )

    # -- steady walk (eq. 5-7) --

    @property
    def saddle(self) -> float:
        r"""The unstable equilibrium :math:`b/a` [rad]; eq. (9) asks :math:`\xi_{1limit} < b/a`."""
        return self.b / self.a

    def separatrix_velocity(self) -> float:
        r"""Rate :math:`b/\sqrt a` [rad/s] at :math:`\xi_1 = 0` that just reaches the saddle.

        Starting from :math:`\xi_1(0) = 0` with a larger :math:`\dot\xi_1(0)` the support legs
        pass :math:`b/a` and fall (line b of the phase plot, sec. 4.3); every steady walk starts
        below it, :math:`\dot\xi_1(0) = (b/\sqrt a)\tanh(\sqrt a T/4)`.
        """
        return self.b / math.sqrt(self.a)

    def steady_initial_state(self, T: float) -> tuple[float, float]:
        r"""Initial state of the steady walk of period T, eq. (5)-(7) with eq. (8).

        Args:
            T: Period [s], > 0.

        Returns:
            :math:`(\xi_1(0), \dot\xi_1(0)) = (0, (b/\sqrt a)\tanh(\sqrt a T/4))` [rad, rad/s].

        Raises:
            InvalidInput: If T is not finite and positive.
        """
        T = _positive("T", T)
        return 0.0, self.b / math.sqrt(self.a) * math.tanh(math.sqrt(self.a) * T / 4.0)

    def xi1_max(self, T: float) -> float:
        r"""Exact maximum support-leg angle of the steady walk, :math:`\xi_1(T_0/2)` [rad].

        :math:`\xi_{1max} = (b/a)(1 - 1/\cosh(\sqrt a T/4))`, from the exact solution of eq. (8)
        under eq. (5)-(7); evaluated as :math:`(b/a)\,2\sinh^2(x/2)/\cosh x` to keep precision
        for small :math:`x = \sqrt a T/4`.

        Args:
            T: Period [s], > 0.

        Raises:
            InvalidInput: If T is not finite and positive.
        """
        return self._xi1_max(_positive("T", T))

    def _xi1_max(self, T: float) -> float:
        x = math.sqrt(self.a) * T / 4.0
        return self.b / self.a * 2.0 * math.sinh(x / 2.0) ** 2 / math.cosh(x)

    def xi1_max_eq10(self, T: float) -> float:
        r"""Small-angle (b dominant) maximum angle :math:`bT^2/32` [rad], the basis of eq. (10).

        Args:
            T: Period [s], > 0.

        Raises:
            InvalidInput: If T is not finite and positive.
        """
        return self.b * _positive("T", T) ** 2 / 32.0

    def t_max_eq10(self, xi_limit: float) -> float:
        r"""Maximum period by eq. (10), :math:`T_{max} = \sqrt{32\xi_{1limit}/b}` [s].

        Args:
            xi_limit: Limit angle :math:`\xi_{1limit}` [rad], > 0 (paper: 10 deg).

        Raises:
            InvalidInput: If xi_limit is not finite and positive, or b = 0.
        """
        xi_limit = _positive("xi_limit", xi_limit)
        if self.b == 0.0:
            raise InvalidInput("b", "is 0: the support legs never roll, eq. (10) gives no limit")
        return math.sqrt(32.0 * xi_limit / self.b)

    def t_max_exact(self, xi_limit: float) -> float:
        r"""Maximum period by the exact steady solution, :math:`\xi_{1max}(T) = \xi_{1limit}` [s].

        Found with :func:`scipy.optimize.brentq` on the exact :meth:`xi1_max` (closed form, for
        reference: :math:`T = (4/\sqrt a)\,\mathrm{arccosh}(1/(1 - a\xi_{1limit}/b))`).

        Args:
            xi_limit: Limit angle :math:`\xi_{1limit}` [rad], with
                :math:`0 < \xi_{1limit} < b/a` (eq. 9).

        Raises:
            InvalidInput: If xi_limit is not in (0, b/a): at or beyond the saddle every period
                is steady, eq. (9) is violated.
        """
        xi_limit = _positive("xi_limit", xi_limit)
        if not xi_limit < self.saddle:
            raise InvalidInput(
                "xi_limit",
                f"{xi_limit!r} rad; eq. (9) needs xi1limit < b/a = {self.saddle!r} rad",
            )
        upper = max(self.t_max_eq10(xi_limit), 1e-3)
        while self._xi1_max(upper) < xi_limit:  # xi1_max increases to b/a, so this ends
            upper *= 2.0
        return float(
            brentq(lambda T: self._xi1_max(T) - xi_limit, 0.0, upper, xtol=1e-15, rtol=1e-15)
        )

    def trajectory(
        self, T: float, t: ArrayLike | None = None, *, samples: int = 101
    ) -> RollTrajectory:
        r"""The steady support-leg motion over one support phase, :math:`0 \le t \le T_0`.

        :math:`\xi_1(t) = (b/a)(1 - \cosh\sqrt a(t - T_0/2)/\cosh(\sqrt a T_0/2))`, the exact
        solution of eq. (8) satisfying eq. (5)-(7).

        Args:
            T: Period [s], > 0.
            t: Times [s] in [0, T/2], scalar or shape (N,); default ``samples`` equally spaced.
            samples: Number of samples when ``t`` is not given, >= 2.

        Returns:
            The samples of xi1 [rad] and its first two time derivatives.

        Raises:
            InvalidInput: If T is not positive, t is outside [0, T/2] or not finite, or
                samples < 2.
        """
        T = _positive("T", T)
        T0 = T / 2.0
        if t is None:
            if int(samples) != samples or samples < 2:
                raise InvalidInput("samples", f"{samples!r}; must be an integer >= 2")
            t = np.linspace(0.0, T0, int(samples))
        t = _times("t", t)
        if np.any(t < -1e-12 * T0) or np.any(t > T0 * (1 + 1e-12)):
            raise InvalidInput("t", f"must lie in the support phase [0, T/2] = [0, {T0!r}] s")
        w = math.sqrt(self.a)
        scale = self.b / self.a / math.cosh(w * T0 / 2.0)
        s = t - T0 / 2.0
        xi1 = self.b / self.a - scale * np.cosh(w * s)
        xi1_dot = -scale * w * np.sinh(w * s)
        return RollTrajectory(*_readonly(t, xi1, xi1_dot, self.a * xi1 - self.b))

    def response(self, t: ArrayLike, *, xi1_0: float, xi1_dot_0: float) -> RollTrajectory:
        r"""Exact solution of eq. (8) from any initial state.

        :math:`\xi_1(t) = b/a + (\xi_1(0) - b/a)\cosh\sqrt a t
        + \dot\xi_1(0)/\sqrt a\,\sinh\sqrt a t`.

        Args:
            t: Times [s] since the initial state, scalar or shape (N,).
            xi1_0: Initial angle :math:`\xi_1(0)` [rad].
            xi1_dot_0: Initial rate :math:`\dot\xi_1(0)` [rad/s].

        Raises:
            InvalidInput: If a value is not finite.
        """
        t = _times("t", t)
        x0, v0 = _finite("xi1_0", xi1_0), _finite("xi1_dot_0", xi1_dot_0)
        w = math.sqrt(self.a)
        c, s = np.cosh(w * t), np.sinh(w * t)
        xi1 = self.saddle + (x0 - self.saddle) * c + v0 / w * s
        xi1_dot = (x0 - self.saddle) * w * s + v0 * c
        return RollTrajectory(*_readonly(t, xi1, xi1_dot, self.a * xi1 - self.b))

    def phase_curve(
        self, *, xi1_0: float, xi1_dot_0: float, duration: float, samples: int = 201
    ) -> RollTrajectory:
        r"""A line of the phase plot of sec. 4.3: :math:`(\xi_1, \dot\xi_1)` from an initial state.

        Args:
            xi1_0: Initial angle [rad].
            xi1_dot_0: Initial rate [rad/s].
            duration: Length of the curve in time [s], > 0.
            samples: Number of samples, >= 2.

        Returns:
            The curve; plot ``xi1_dot`` against ``xi1``.

        Raises:
            InvalidInput: If a value is not finite, duration <= 0 or samples < 2.
        """
        duration = _positive("duration", duration)
        if int(samples) != samples or samples < 2:
            raise InvalidInput("samples", f"{samples!r}; must be an integer >= 2")
        t = np.linspace(0.0, duration, int(samples))
        return self.response(t, xi1_0=xi1_0, xi1_dot_0=xi1_dot_0)

    def phase_lines(
        self, T: float, *, overshoot: float = 1.1, samples: int = 201
    ) -> tuple[RollTrajectory, RollTrajectory]:
        r"""Lines a and b of the phase plot of sec. 4.3.

        Line a: the steady reciprocation of period T over one support phase (eq. 5-7). Line b:
        from :math:`\xi_1(0) = 0` with ``overshoot`` times :meth:`separatrix_velocity`, the
        support legs pass the saddle :math:`b/a` and fall; drawn over the same time.

        Args:
            T: Period [s], > 0.
            overshoot: Ratio of line b's initial rate to the separatrix rate, > 1.
            samples: Samples per line, >= 2.

        Raises:
            InvalidInput: If T <= 0, overshoot <= 1 or samples < 2.
        """
        T = _positive("T", T)
        if not _positive("overshoot", overshoot) > 1.0:
            raise InvalidInput("overshoot", f"{overshoot!r}; must be > 1 for line b to fall")
        x0, v0 = self.steady_initial_state(T)
        line_a = self.phase_curve(xi1_0=x0, xi1_dot_0=v0, duration=T / 2.0, samples=samples)
        v_b = overshoot * self.separatrix_velocity()
        line_b = self.phase_curve(xi1_0=0.0, xi1_dot_0=v_b, duration=T / 2.0, samples=samples)
        return line_a, line_b

    @staticmethod
    def xi2(t: ArrayLike, *, T: float, xi2_max: float = 0.0) -> np.ndarray:
        r"""Body angle of eq. (42): :math:`\xi_2 = \xi_{2max}\sin^2(\pi t/T_0) + 3\pi/2` [rad].

        The paper sets :math:`\xi_{2max} = 0` for eq. (44); eq. (43) bounds it by 0.1 rad.

        Args:
            t: Times in the support phase [s], scalar or shape (N,).
            T: Period [s], > 0; :math:`T_0 = T/2`.
            xi2_max: Amplitude [rad], 0 <= xi2_max < 0.1 (eq. 43).

        Raises:
            InvalidInput: If T <= 0, xi2_max is outside [0, 0.1) or t is not finite.
        """
        T0 = _positive("T", T) / 2.0
        amp = _positive("xi2_max", xi2_max, allow_zero=True)
        if not amp < 0.1:
            raise InvalidInput("xi2_max", f"{xi2_max!r} rad; eq. (43) needs 0 < xi2max < 0.1 rad")
        t = _times("t", t)
        return amp * np.sin(np.pi * t / T0) ** 2 + 1.5 * np.pi


def _eq45(
    m1: float, p1: float, l1: float, J1: float, m2: float, p2: float, g: float
) -> tuple[float, float, float]:
    J = J1 + m1 * p1**2 + m2 * l1**2
    return J, (m1 * p1 + m2 * l1) * g / J, m2 * p2 * g / J


def pace_pendulum_parameters(
    model: pin.Model | object,
    q: ArrayLike | None = None,
    support_legs: Sequence[str] = ("FR", "HR"),
    *,
    data: pin.Data | None = None,
    pivot: Literal["sole", "ankle"] = "sole",
    hip_roll_joint: str = "{leg}_hip_roll",
    ankle_roll_joint: str = "{leg}_ankle_roll",
    foot_frame: str = "{leg}_foot",
) -> PacePendulum:
    r"""The pace roll pendulum of App. B, computed with Pinocchio at a standing configuration.

    Link 1 is the two support legs below their hip roll joints (the subtrees of the hip roll
    joints, from ``crba``'s composite inertias); link 2 is everything else (body and swinging
    legs). Heights are measured from the pivot line: the line through the two support soles
    (``pivot="sole"``, the paper's model) or through the two ankle roll joints
    (``pivot="ankle"``, where the flat feet below the ankle roll joints belong to neither link).
    ``J``, ``a``, ``b`` follow by eq. (45).

    Args:
        model: A ``pinocchio.Model`` (paper base, free flyer or fixed base), or a robot object
            with a ``.model`` attribute.
        q: Configuration, shape (model.nq,); default ``pin.neutral(model)`` (legs straight and
            vertical). The support soles must be level; the base height does not matter.
        support_legs: The lateral pair of support legs, e.g. ``("FR", "HR")``.
        data: Pinocchio data to use (overwritten); default a new one.
        pivot: ``"sole"`` or ``"ankle"``, see above.
        hip_roll_joint: Name pattern of a leg's hip roll joint.
        ankle_roll_joint: Name pattern of a leg's ankle roll joint (``pivot="ankle"`` only).
        foot_frame: Name pattern of a leg's sole frame (``pivot="sole"`` only).

    Returns:
        The pendulum, with ``g`` from ``model.gravity``.

    Raises:
        InvalidInput: On a wrong q, support_legs or pivot, or if the pivots or hips are not
            level.
        UnknownLeg: If a support leg has no hip roll (or ankle roll) joint.
        UnknownFrame: If a support leg has no sole frame.
    """
    model = _as_model(model)
    q = _configuration(model, q)
    legs = _leg_pair(support_legs)
    if pivot not in ("sole", "ankle"):
        raise InvalidInput("pivot", f"{pivot!r}; valid: 'sole', 'ankle'")
    hips = [_joint_id(model, leg, hip_roll_joint) for leg in legs]
    data = model.createData() if data is None else data
    g = _gravity(model)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    pin.crba(model, data, q, pin.Convention.WORLD)  # composite inertias data.oYcrb, world frame

    link1 = data.oYcrb[hips[0]] + data.oYcrb[hips[1]]
    link2 = _total_inertia(model, data) - link1
    if pivot == "sole":
        frames = [_frame_id(model, leg, foot_frame) for leg in legs]
        points = [data.oMf[f].translation.copy() for f in frames]
    else:
        ankles = [_joint_id(model, leg, ankle_roll_joint) for leg in legs]
        points = [data.oMi[j].translation.copy() for j in ankles]
        link1 = link1 - data.oYcrb[ankles[0]] - data.oYcrb[ankles[1]]
    u, n = _level_line(points[0], points[1], f"support {pivot}s")
    z0 = 0.5 * (points[0][2] + points[1][2])
    hip_points = [data.oMi[j].translation.copy() for j in hips]
    _level_line(hip_points[0], hip_points[1], "support hips")
    hip_mid = 0.5 * (hip_points[0] + hip_points[1])

    c2 = link2.lever
    return PacePendulum.from_parts(
        m1=link1.mass,
        p1=float(link1.lever[2] - z0),
        l1=float(hip_mid[2] - z0),
        J1=float(u @ link1.inertia @ u),
        m2=link2.mass,
        p2=abs(float(n @ (c2 - hip_mid))),
        g=g,
        h2=float(c2[2] - hip_mid[2]),
        support_legs=legs,
    )


def bound_pendulum_parameters(
    model: pin.Model | object,
    q: ArrayLike | None = None,
    support_legs: Sequence[str] = ("FR", "FL"),
    *,
    data: pin.Data | None = None,
    hip_pitch_joint: str = "{leg}_hip_pitch",
    foot_frame: str = "{leg}_foot",
) -> PacePendulum:
    r"""The pitch pendulum of bound about a fore or hind support line (module docstring).

    :func:`pace_pendulum_parameters` with the support pair's hip **pitch** joints as the joints
    between link 1 and link 2: link 1 is the two support legs below their hip pitch joints, link 2
    everything else; ``J1`` is link 1's inertia about the (lateral) support line's direction,
    ``p2`` the horizontal distance from the hip pitch axis to link 2's centre of mass across that
    line (the fore-hind half distance). The hip pitch axes must be parallel to the support line,
    as the model's pivot and hip axes are.

    Args:
        model: A ``pinocchio.Model`` (paper base, free flyer or fixed base), or a robot object
            with a ``.model`` attribute.
        q: Configuration, shape (model.nq,); default ``pin.neutral(model)`` (legs straight and
            vertical). The support soles and hips must be level.
        support_legs: The fore pair ``("FR", "FL")`` or the hind pair ``("HR", "HL")``.
        data: Pinocchio data to use (overwritten); default a new one.
        hip_pitch_joint: Name pattern of a leg's hip pitch joint (a 1-dof revolute joint).
        foot_frame: Name pattern of a leg's sole frame.

    Returns:
        The pendulum (``support_legs`` set), with ``g`` from ``model.gravity``.

    Raises:
        InvalidInput: On a wrong q or support_legs, if the soles or hips are not level, or if a
            hip pitch axis is not parallel to the support line (within 1e-6 rad).
        UnknownLeg: If a support leg has no hip pitch joint.
        UnknownFrame: If a support leg has no sole frame.
    """
    inner = _as_model(model)
    qv = _configuration(inner, q)
    legs = _leg_pair(support_legs)
    data = inner.createData() if data is None else data
    joints = [_joint_id(inner, leg, hip_pitch_joint) for leg in legs]
    frames = [_frame_id(inner, leg, foot_frame) for leg in legs]
    pin.computeJointJacobians(inner, data, qv)
    pin.updateFramePlacements(inner, data)
    u, _ = _level_line(
        data.oMf[frames[0]].translation, data.oMf[frames[1]].translation, "support soles"
    )
    for leg, jid in zip(legs, joints, strict=True):
        joint = inner.joints[jid]
        if joint.nv != 1:
            raise InvalidInput("hip_pitch_joint", f"{joint.shortname()} of {leg} is not 1-dof")
        w = pin.getJointJacobian(inner, data, jid, pin.ReferenceFrame.WORLD)[3:, joint.idx_v]
        norm = float(np.linalg.norm(w))
        if norm == 0.0 or float(np.linalg.norm(np.cross(w / norm, u))) > 1e-6:
            raise InvalidInput(
                "support_legs",
                f"the hip pitch axis of {leg} ({np.round(w / max(norm, 1e-300), 6).tolist()}) is "
                f"not parallel to the support line {np.round(u, 6).tolist()}",
            )
    return pace_pendulum_parameters(
        inner, qv, legs, data=data, hip_roll_joint=hip_pitch_joint, foot_frame=foot_frame
    )


# ---- trot: the inverted pendulum about the diagonal support line --------------------------------


@dataclass(frozen=True)
class TrotPendulum:
    r"""The trot roll pendulum of sec. 4.2 about the diagonal support line.

    :math:`\ddot\theta = a\theta`, :math:`a = m g h / J`; released at rest from
    :math:`\theta_0(S) = (\mathrm{offset0} + \mathrm{k\_stride}\,S)/h`, the angle reaches
    :math:`\theta_0(S)\cosh(\sqrt a T/2)` at the end of the support phase :math:`T_0 = T/2`. The
    walk is tolerable while that stays below ``xi_limit`` (the one tolerance parameter, set by
    :meth:`calibrate`). See the module docstring for the model.

    Attributes:
        J: Inertia of the whole robot about the diagonal support line [kg m^2].
        a: :math:`m g h / J` [1/s^2].
        m: Total mass [kg].
        h: Height of the CoM above the support line [m].
        offset0: CoM offset from the pivot line at S = 0 in the worst case, the sole's half width
            across the line plus the CoM's own offset [m].
        k_stride: Growth of that offset with the stride, :math:`|n_x|/2` [m/m].
        g: Gravitational acceleration [m/s^2].
        xi_limit: Calibrated limit angle [rad], or None before :meth:`calibrate`.
        support_legs: Names of the two diagonal support legs.
    """

    J: float
    a: float
    m: float
    h: float
    offset0: float
    k_stride: float
    g: float = 9.81
    xi_limit: float | None = None
    support_legs: tuple[str, ...] = ()

    def __post_init__(self):
        for name in ("J", "a", "m", "h", "offset0", "g"):
            _positive(name, getattr(self, name))
        _positive("k_stride", self.k_stride, allow_zero=True)
        if self.xi_limit is not None:
            _positive("xi_limit", self.xi_limit)
        expected = self.m * self.g * self.h / self.J
        if not math.isclose(self.a, expected, rel_tol=1e-9):
            raise InvalidInput("a", f"{self.a!r} disagrees with m g h / J = {expected!r}")

    def initial_angle(self, stride: float) -> float:
        r"""Initial angle :math:`\theta_0(S)` [rad] of the pendulum for a stride S.

        Args:
            stride: Stride S relative to the body [m], >= 0.

        Raises:
            InvalidInput: If stride is negative or not finite.
        """
        S = _positive("stride", stride, allow_zero=True)
        return (self.offset0 + self.k_stride * S) / self.h

    def final_angle(self, T: float, stride: float) -> float:
        r"""Angle at the end of the support phase, :math:`\theta_0(S)\cosh(\sqrt a T/2)` [rad].

        Args:
            T: Period [s], > 0.
            stride: Stride [m], >= 0.

        Raises:
            InvalidInput: If T <= 0 or stride < 0.
        """
        T = _positive("T", T)
        return self.initial_angle(stride) * math.cosh(math.sqrt(self.a) * T / 2.0)

    @property
    def tolerable_growth(self) -> float:
        r"""The calibrated tolerable growth :math:`\theta_{limit}/\theta_0(0)` of the angle."""
        return self._limit() / self.initial_angle(0.0)

    def calibrate(self, T_max_at_S0: float) -> TrotPendulum:
        r"""The pendulum with ``xi_limit`` set so that :math:`T_{max}(S = 0)` is the given value.

        :math:`\theta_{limit} = \theta_0(0)\cosh(\sqrt a T_{max}/2)`.

        Args:
            T_max_at_S0: Measured maximum period of trot at S = 0 [s] (paper sec. 4.2: 0.8 s,
                :data:`TROT_T_MAX_S0_PAPER`).

        Raises:
            InvalidInput: If T_max_at_S0 is not finite and positive.
        """
        return replace(self, xi_limit=float(self.final_angle(T_max_at_S0, 0.0)))

    def t_max(self, stride: float) -> float:
        r"""Predicted maximum period of trot for a stride S [s].

        The root of :math:`\theta_0(S)\cosh(\sqrt a T/2) = \theta_{limit}`, that is
        :math:`T_{max} = (2/\sqrt a)\,\mathrm{arccosh}(\theta_{limit}/\theta_0(S))`; 0 when the
        initial angle already exceeds the limit.

        Args:
            stride: Stride S [m], >= 0.

        Raises:
            InvalidInput: If stride < 0, or the pendulum is not calibrated.
        """
        ratio = self._limit() / self.initial_angle(stride)
        return 2.0 / math.sqrt(self.a) * math.acosh(ratio) if ratio > 1.0 else 0.0

    def _limit(self) -> float:
        if self.xi_limit is None:
            raise InvalidInput("xi_limit", "not calibrated; call calibrate(T_max_at_S0) first")
        return self.xi_limit


def trot_pendulum_parameters(
    model: pin.Model | object,
    q: ArrayLike | None = None,
    support_legs: Sequence[str] = ("FR", "HL"),
    *,
    sole: tuple[float, float],
    data: pin.Data | None = None,
    foot_frame: str = "{leg}_foot",
) -> TrotPendulum:
    r"""The trot pendulum of sec. 4.2, computed with Pinocchio at a standing configuration.

    The whole robot (hip roll joints locked) tilts about the line through the two diagonal
    support soles: ``J`` is its inertia about that line (Pinocchio spatial inertias of all
    bodies), ``h`` the CoM height above it, ``offset0`` the sole half width across the line
    :math:`h_x|n_x| + h_y|n_y|` plus the CoM's own offset from the line, ``k_stride`` =
    :math:`|n_x|/2`, with :math:`n` the line's horizontal unit normal. The stride is along world x.

    Args:
        model: A ``pinocchio.Model`` (any base) or a robot object with ``.model``.
        q: Configuration, shape (model.nq,); default ``pin.neutral(model)``. The support soles
            must be level.
        support_legs: The diagonal pair, e.g. ``("FR", "HL")``.
        sole: Sole half lengths ``(hx, hy)`` along the foot frame's x and y [m], > 0.
        data: Pinocchio data to use (overwritten); default a new one.
        foot_frame: Name pattern of a leg's sole frame.

    Returns:
        The uncalibrated pendulum (``xi_limit`` None); call :meth:`TrotPendulum.calibrate`.

    Raises:
        InvalidInput: On a wrong q, support_legs or sole, or if the soles are not level or the CoM
            is not above them.
        UnknownFrame: If a support leg has no sole frame.
    """
    model = _as_model(model)
    q = _configuration(model, q)
    legs = _leg_pair(support_legs)
    try:
        hx, hy = sole
    except (TypeError, ValueError):
        raise InvalidInput("sole", f"{sole!r}; expected (hx, hy) in m") from None
    hx, hy = _positive("sole hx", hx), _positive("sole hy", hy)
    frames = [_frame_id(model, leg, foot_frame) for leg in legs]
    data = model.createData() if data is None else data
    g = _gravity(model)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    p_a, p_b = (data.oMf[f].translation.copy() for f in frames)
    u, n = _level_line(p_a, p_b, "support soles")
    whole = _total_inertia(model, data)
    c = whole.lever
    h = float(c[2] - 0.5 * (p_a[2] + p_b[2]))
    if not h > 0.0:
        raise InvalidInput("q", f"the CoM is {h!r} m above the support soles; must be above")
    J = _inertia_about_line(whole, p_a, u)
    offset0 = float(hx * abs(n[0]) + hy * abs(n[1]) + abs(n @ (c - p_a)))
    return TrotPendulum(
        J=J,
        a=whole.mass * g * h / J,
        m=whole.mass,
        h=h,
        offset0=offset0,
        k_stride=abs(float(n[0])) / 2.0,
        g=g,
        support_legs=legs,
    )


# ---- swing leg (sec. 5, App. C) -----------------------------------------------------------------


def swing_leg_inertia(
    model: pin.Model | object,
    leg: str,
    q: ArrayLike | None = None,
    *,
    data: pin.Data | None = None,
    hip_pitch_joint: str = "{leg}_hip_pitch",
) -> float:
    r"""Moment of inertia J of a swinging leg about its hip pitch axis [kg m^2] (sec. 5, eq. 12).

    It is the inertia of everything below the hip pitch joint about that joint's axis: the
    diagonal element of the joint-space inertia matrix, :math:`S^T Y^{crb} S`, with the
    composite rigid-body inertia :math:`Y^{crb}` of the joint's subtree (``pin.crba``).

    Args:
        model: A ``pinocchio.Model`` or a robot object with ``.model``.
        leg: Leg name, e.g. ``"FR"``.
        q: Configuration, shape (model.nq,); default ``pin.neutral(model)`` (leg straight, as the
            paper's J).
        data: Pinocchio data to use (overwritten); default a new one.
        hip_pitch_joint: Name pattern of a leg's hip pitch joint (a 1-dof joint).

    Raises:
        InvalidInput: On a wrong q, or if the hip pitch joint is not a 1-dof joint.
        UnknownLeg: If the leg has no hip pitch joint.
    """
    model = _as_model(model)
    q = _configuration(model, q)
    joint = model.joints[_joint_id(model, leg, hip_pitch_joint)]
    if joint.nv != 1:
        raise InvalidInput("hip_pitch_joint", f"{joint.shortname()} has nv = {joint.nv}, not 1")
    data = model.createData() if data is None else data
    M = pin.crba(model, data, q)
    return float(M[joint.idx_v, joint.idx_v])
