r"""Centre-of-mass shift of a crawl on point feet: the body sways into each support triangle.

A crawl planned level at constant speed has, with point feet, a static margin of zero or less: the
centre of mass crosses the diagonal between the two legs that stay down just as the next foot
touches down (docs/gaits.md). With three point feet on the floor the contact forces can put the
centre of pressure (zero-moment point, ZMP) anywhere inside their triangle, and nowhere else; so the
base is shifted horizontally, ``s(t) = (s_x, s_y)``, for the ZMP to lie well inside the support
polygon of every sample.

Model (the linear inverted pendulum, cart-table form). The centre of mass at the constant height
:math:`z_c` of the standing pose, :math:`c(t) = (V t, 0) + c_0 + s(t)` (:math:`c_0` its horizontal
offset from the base at the standing pose), has the ZMP

.. math:: p = c - \frac{z_c}{g}\,\ddot c = (V t, 0) + c_0 + s - \ddot s / \omega^2,
          \qquad \omega^2 = g / z_c .

Target. At each sample the support polygon's vertex centroid :math:`m` is inside it, and so is the
point :math:`\pi` of the polygon closest to the unshifted centre of mass. The target ZMP is
:math:`p^* = \pi + \lambda (m - \pi)` with :data:`SHIFT_FRACTION` :math:`\lambda`: its distance to
the polygon's boundary is at least :math:`\lambda` times the centroid's (the distance to the
boundary is concave on a convex polygon), and the body moves no further than that asks.

Solution. :math:`s` is a periodic cubic spline through its values at the samples of one cycle, so
:math:`\dot s, \ddot s` are exact derivatives of one C² function (``D_1 s``, ``D_2 s``), and the
collocation conditions :math:`(I - D_2/\omega^2)\,s = p^* - (V t, 0) - c_0` at every sample are one
linear system per axis. The full dynamics (swing legs, the legs' own motion) shift the true ZMP a
little from the model's; the margin :math:`\lambda` leaves room for it, and the torque solve checks
every sample with the full equations of motion.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planners.static_margin import polygon_margin, support_polygon
from quadruped_dyn.exceptions import InvalidInput

__all__ = ["SHIFT_FRACTION", "triangle_shift"]

SHIFT_FRACTION = 0.5
"""λ: the target ZMP lies this fraction of the way from the support polygon's point nearest the
unshifted centre of mass to the polygon's vertex centroid."""

_G = 9.81


def _closest_point(point: NDArray[np.float64], poly: NDArray[np.float64]) -> NDArray[np.float64]:
    """The point of a convex polygon (vertices counter-clockwise, (H, 2)) nearest ``point``."""
    if polygon_margin(point, poly) > 0.0:
        return point
    best, dist = poly[0], np.inf
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        d = b - a
        s = float(np.clip((point - a) @ d / max(float(d @ d), 1e-300), 0.0, 1.0))
        c = a + s * d
        if float(np.linalg.norm(point - c)) < dist:
            best, dist = c, float(np.linalg.norm(point - c))
    return best


def triangle_shift(
    t: NDArray[np.float64],
    contact: NDArray[np.bool_],
    feet: NDArray[np.float64],
    speed: float,
    com_offset: NDArray[np.float64],
    com_height: float,
    period: float,
) -> NDArray[np.float64]:
    r"""The horizontal base shift of one cycle that puts the model's ZMP inside every support.

    Args:
        t: Sample times of one cycle [s], shape (N,), increasing, within one period.
        contact: Stance flags, shape (N, L); every sample needs at least three feet down.
        feet: Foot positions in the world frame [m], shape (N, L, 3).
        speed: Walking speed :math:`V` [m/s] of the unshifted base along world x.
        com_offset: :math:`c_0`, the centre of mass's horizontal offset from the base [m],
            shape (2,).
        com_height: :math:`z_c`, the centre of mass's height above the floor [m], > 0.
        period: The period T [s] (the shift is periodic).

    Returns:
        ``(3, N, 2)``: the shift [m], its rate [m/s] and its acceleration [m/s²] along world x, y.

    Raises:
        InvalidInput: If a sample has fewer than three feet down (no support polygon to shift
            into: the one-line reason names the sample).
    """
    from scipy.interpolate import CubicSpline

    N = len(t)
    unshifted = np.column_stack([speed * t, np.zeros(N)]) + com_offset
    target = np.zeros((N, 2))
    for i in range(N):
        if int(contact[i].sum()) < 3:
            raise InvalidInput(
                "gait",
                f"a centre-of-mass shift needs three feet down; sample {i} (t = {t[i]:.4g} s) "
                f"has {int(contact[i].sum())}",
            )
        poly = support_polygon(feet[i, contact[i], :2])
        near = _closest_point(unshifted[i], poly)
        target[i] = near + SHIFT_FRACTION * (poly.mean(axis=0) - near)
    knots = np.append(t, t[0] + period)
    eye = np.vstack([np.eye(N), np.eye(N)[:1]])
    spl = CubicSpline(knots, eye, bc_type="periodic")
    D1 = spl.derivative(1)(t)
    D2 = spl.derivative(2)(t)
    omega2 = _G / com_height
    s = np.linalg.solve(np.eye(N) - D2 / omega2, target - unshifted)
    return np.stack([s, D1 @ s, D2 @ s])
