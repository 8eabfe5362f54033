r"""Energy of one steady walking cycle: Joule loss, positive mechanical work and consumption.

The paper's symbols (sec. 6.1):

.. math::

    E_m = \int_0^T \sum_i \delta(u_i \dot\theta_i)\,dt, \qquad
    \delta(x) = \max(x, 0)                                              \qquad \text{(eq. 20)}

    E_e = \int_0^T \sum_i R_i \Bigl(\frac{u_i}{G_i K_i}\Bigr)^2 dt       \qquad \text{(eq. 21)}

    P = \frac{E_e}{V_G T}                                                \qquad \text{(eq. 22)}

with the joint torques :math:`u_i` [N·m], joint rates :math:`\dot\theta_i` [rad/s], and each
motor's armature resistance :math:`R_i`, gear ratio :math:`G_i` and torque constant :math:`K_i`
(``robot.motors``; the weights :math:`R_i/(G_iK_i)^2` are ``robot.joule_weights``). :math:`P` is
the energy consumed per metre walked [J/m].

Integration over one cycle. A steady walk (assumption 6) is periodic with period :math:`T`, and
its samples are uniform, :math:`t_j = j\,T/n` for :math:`j = 0, \dots, nc - 1` (``n`` samples per
cycle, ``c`` whole cycles, the convention of ``planners.wholebody``). The integral over one cycle
is then the rectangle rule on the samples of the cycle, averaged over the ``c`` cycles:

.. math:: \int_0^T y\,dt \approx \frac{T}{n}\,\frac{1}{c}\sum_{j=0}^{nc-1} y(t_j).

For a periodic signal this rule (the periodic trapezoidal rule) is spectrally accurate: it
integrates every Fourier harmonic of order below ``n`` exactly, so a smooth periodic signal is
integrated to machine precision with few samples. The integrands here are not always smooth: the
torques may jump at touch-down and lift-off (contact switching), and :math:`\delta` has a kink, so
for real trajectories the error is :math:`O(T/n)` at those instants; ``n`` must be chosen
accordingly (the report uses 40 per cycle in quick mode and 100 by default).

Samples whose torques are not valid (NaN: an infeasible QP sample, see
:class:`~quadruped_dyn.trajectory.Trajectory`) make the energies NaN: an infeasible walk has no
energy consumption. :attr:`CycleEnergy.feasible` says whether every sample was valid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.validation import positive_array, positive_real

if TYPE_CHECKING:
    from quadruped_dyn.robot import Robot
    from quadruped_dyn.trajectory import Trajectory

__all__ = [
    "CycleEnergy",
    "cycle_energy",
    "cycle_integral",
    "energy_consumption",
    "joule_loss",
    "positive_work",
]

_UNIFORM_RTOL = 1e-9  # relative tolerance on the sample spacing T / n


def _period(period: float) -> float:
    return positive_real("period", period, unit="s")


def _samples_per_cycle(t: NDArray[np.float64], T: float) -> tuple[int, int]:
    """Samples per cycle n and number of whole cycles c of uniform samples t_j = j T / n."""
    N = t.shape[0]
    if N < 2:
        raise InvalidInput("t", f"{N} samples; at least 2 are needed to integrate over a cycle")
    dt = float(t[1] - t[0])
    if not dt > 0.0:
        raise InvalidInput("t", "times must be strictly increasing")
    n = round(T / dt)
    if n < 1 or not math.isclose(n * dt, T, rel_tol=1e-6):
        raise InvalidInput(
            "t",
            f"sample spacing {dt!r} s does not divide the period {T!r} s into whole samples",
        )
    expected = t[0] + np.arange(N) * (T / n)
    if not np.allclose(t, expected, rtol=0.0, atol=_UNIFORM_RTOL * T * max(1, N / n)):
        raise InvalidInput("t", f"samples are not uniform with spacing T / {n} = {T / n!r} s")
    if N % n != 0:
        raise InvalidInput("t", f"{N} samples are not whole cycles of {n} samples (period {T!r} s)")
    return n, N // n


def cycle_integral(t: ArrayLike, y: ArrayLike, *, period: float) -> float:
    r"""Integral over one period of a periodic signal sampled uniformly over whole cycles.

    :math:`\int_0^T y\,dt \approx (T/n)(1/c)\sum_j y(t_j)` (module docstring): the rectangle rule
    over each cycle, averaged over the ``c`` cycles; spectrally accurate for a smooth periodic
    signal.

    Args:
        t: Sample times [s], shape (N,), uniform with spacing ``period / n`` for an integer n,
            N a multiple of n (whole cycles); the first sample may be at any phase.
        y: Samples, shape (N,) or (N, ...) (integrated along axis 0 and summed over the rest).
        period: The signal's period T [s], > 0.

    Returns:
        The integral over one period (unit of y times s); NaN if any sample of y is NaN.

    Raises:
        InvalidInput: If the period is not positive, the times are not uniform over whole cycles,
            or the shapes do not match.
    """
    T = _period(period)
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1:
        raise InvalidInput("t", f"shape {t.shape}; expected (N,)")
    if y.ndim < 1 or y.shape[0] != t.shape[0]:
        raise InvalidInput("y", f"shape {y.shape}; expected ({t.shape[0]}, ...)")
    if not np.all(np.isfinite(t)):
        raise InvalidInput("t", "contains NaN or inf")
    n, c = _samples_per_cycle(t, T)
    return float(np.sum(y) * (T / n) / c)


def joule_loss(t: ArrayLike, u: ArrayLike, weights: ArrayLike, *, period: float) -> float:
    r"""Joule loss of the motors over one cycle, eq. (21) [J].

    :math:`E_e = \int_0^T \sum_i w_i u_i^2\,dt`, :math:`w_i = R_i/(G_iK_i)^2`.

    Args:
        t: Sample times [s], shape (N,), uniform over whole cycles (see :func:`cycle_integral`).
        u: Joint torques [N·m], shape (N, k).
        weights: :math:`R_i/(G_iK_i)^2` [W/(N·m)²], shape (k,) (``robot.joule_weights``).
        period: Period T [s], > 0.

    Returns:
        :math:`E_e` [J]; NaN if a torque is NaN.

    Raises:
        InvalidInput: On wrong shapes, negative or non-finite weights, or non-uniform samples.
    """
    u = np.asarray(u, dtype=float)
    w = np.asarray(weights, dtype=float)
    if u.ndim != 2 or w.shape != (u.shape[1],):
        raise InvalidInput("u, weights", f"shapes {u.shape}, {w.shape}; expected (N, k), (k,)")
    positive_array("weights", w, allow_zero=True)
    return cycle_integral(t, u**2 @ w, period=period)


def positive_work(t: ArrayLike, u: ArrayLike, theta_dot: ArrayLike, *, period: float) -> float:
    r"""Positive mechanical work of the joints over one cycle, eq. (20) [J].

    :math:`E_m = \int_0^T \sum_i \delta(u_i\dot\theta_i)\,dt`, :math:`\delta(x) = \max(x, 0)`:
    the work the motors deliver; negative (braking) power is not recovered.

    Args:
        t: Sample times [s], shape (N,), uniform over whole cycles (see :func:`cycle_integral`).
        u: Joint torques [N·m], shape (N, k).
        theta_dot: Joint rates [rad/s], shape (N, k), same joint order.
        period: Period T [s], > 0.

    Returns:
        :math:`E_m` [J]; NaN if a torque is NaN.

    Raises:
        InvalidInput: On wrong shapes or non-uniform samples.
    """
    u = np.asarray(u, dtype=float)
    w = np.asarray(theta_dot, dtype=float)
    if u.ndim != 2 or w.shape != u.shape:
        raise InvalidInput("u, theta_dot", f"shapes {u.shape}, {w.shape}; expected equal (N, k)")
    power = u * w
    return cycle_integral(
        t, np.where(np.isnan(power), np.nan, np.maximum(power, 0.0)), period=period
    )


def energy_consumption(E_e: float, *, speed: float, period: float) -> float:
    r"""Energy consumed per unit distance, :math:`P = E_e/(V_G T)`, eq. (22) [J/m].

    Args:
        E_e: Joule loss over one cycle [J] (eq. 21).
        speed: Walking speed :math:`V_G` [m/s], > 0.
        period: Period T [s], > 0.

    Raises:
        InvalidInput: If speed or period is not finite and positive.
    """
    T = _period(period)
    try:
        V = float(speed)
    except (TypeError, ValueError):
        raise InvalidInput("speed", f"{speed!r} is not a number [m/s]") from None
    if not math.isfinite(V) or V <= 0.0:
        raise InvalidInput("speed", f"{speed!r}; P = E_e / (V_G T) needs a speed > 0 [m/s]")
    return float(E_e) / (V * T)


@dataclass(frozen=True)
class CycleEnergy:
    r"""Energy of one steady cycle of a walk (eq. 20-22).

    Attributes:
        E_e: Joule loss per cycle [J], eq. (21).
        E_m: Positive mechanical work per cycle [J], eq. (20).
        P: Energy consumption [J/m], eq. (22); NaN when the speed is 0.
        speed: Walking speed :math:`V_G = S/(\alpha T)` [m/s].
        period: Period T [s].
        samples_per_cycle: Samples per cycle n.
        cycles: Whole cycles c averaged over.
        feasible: Whether every sample had valid (finite) torques.
    """

    E_e: float
    E_m: float
    P: float
    speed: float
    period: float
    samples_per_cycle: int
    cycles: int
    feasible: bool


def cycle_energy(robot: Robot, trajectory: Trajectory) -> CycleEnergy:
    r"""Energies of one steady cycle of a trajectory with the robot's motors (eq. 20-22).

    The period, stride and duty factor are ``trajectory.meta``'s (``docs/trajectory-file.md``);
    the speed is :math:`V_G = S/(\alpha T)` (eq. 11 generalised). The joint rates of eq. (20) are
    the actuated joints' velocities ``trajectory.v[:, robot.actuated_v_idx]``.

    Args:
        robot: The :class:`~quadruped_dyn.robot.Robot` the trajectory was computed for (its
            ``actuated_joints`` must match ``meta.actuated_joints``).
        trajectory: A :class:`~quadruped_dyn.trajectory.Trajectory` sampled uniformly over whole
            cycles of ``meta.period``.

    Returns:
        The cycle's energies; NaN energies (``feasible`` False) if a sample is infeasible.

    Raises:
        InvalidInput: If the joints do not match the robot, or the samples are not uniform over
            whole cycles.
    """
    meta = trajectory.meta
    if meta.actuated_joints != tuple(robot.actuated_joints):
        raise InvalidInput(
            "trajectory.meta",
            f"actuated joints {list(meta.actuated_joints)} differ from the robot's "
            f"{list(robot.actuated_joints)}",
        )
    # period > 0, stride >= 0 and 0 < duty factor < 1, all finite: checked by TrajectoryMeta
    T = meta.period
    S = meta.stride
    alpha = meta.duty_factor
    t = trajectory.t
    u = trajectory.u
    n, c = _samples_per_cycle(np.asarray(t, dtype=float), T)
    E_e = joule_loss(t, u, robot.joule_weights, period=T)
    E_m = positive_work(t, u, trajectory.v[:, robot.actuated_v_idx], period=T)
    V = S / (alpha * T)
    P = energy_consumption(E_e, speed=V, period=T) if V > 0.0 else math.nan
    return CycleEnergy(
        E_e=E_e,
        E_m=E_m,
        P=P,
        speed=V,
        period=T,
        samples_per_cycle=n,
        cycles=c,
        feasible=bool(np.all(np.isfinite(u))),
    )
