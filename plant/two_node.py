"""The exact solution of the room's linear two-node heat balance over one interval, ``dx/dt = A x + b``:

    x(h) = x* + exp(A h) (x0 - x*),    x* = -A^-1 b,    mean of x_1 over h = x*_1 + [A^-1 (exp(A h) - I) (x0 - x*)]_1 / h

with exp(A h) of the 2x2 matrix by Sylvester's formula. Two implementations of the same algebra, kept
equal by tests/plant/test_two_node.py (random physical inputs, 1e-9 relative):

* `step` (numba, scalars): the simulator kernel's sub-step (`plant.physics.air_loop_substep`), with the
  repeated-eigenvalue limit for a vanishing discriminant (no equipment-to-air coupling);
* `step_batch` (numpy, elementwise over arrays): the grey-box identification's free run over chunks of a
  trend log (`plant.identify.greybox.simulate`); its coupling K > 0 keeps the eigenvalues distinct, and the
  discriminant is floored at 1e-30 instead. numpy's vectorised exp is not numba's, so one shared scalar
  loop would move the identification's results in the last bits.

The state x = (air, mass) temperature; A is real with real eigenvalues (a12 a21 >= 0 for the room).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def expm2(a11: float, a12: float, a21: float, a22: float, h: float) -> tuple[float, float, float, float]:
    """exp(A h) of a 2x2 matrix with real eigenvalues (Sylvester's formula; the limit for equal ones)."""
    tr = a11 + a22
    det = a11 * a22 - a12 * a21
    disc = max(tr * tr * 0.25 - det, 0.0)
    s = math.sqrt(disc)
    l1 = tr * 0.5 + s
    l2 = tr * 0.5 - s
    if s < 1e-12:
        e = math.exp(l1 * h)
        return e * (1.0 + (a11 - l1) * h), e * a12 * h, e * a21 * h, e * (1.0 + (a22 - l1) * h)
    e1 = math.exp(l1 * h)
    e2 = math.exp(l2 * h)
    c = 1.0 / (l1 - l2)
    return (
        c * (e1 * (a11 - l2) - e2 * (a11 - l1)),
        c * (e1 - e2) * a12,
        c * (e1 - e2) * a21,
        c * (e1 * (a22 - l2) - e2 * (a22 - l1)),
    )


@njit(cache=True)
def step(
    a11: float, a12: float, a21: float, a22: float, b1: float, b2: float, x1: float, x2: float, h: float
) -> tuple[float, float, float]:
    """(x1, x2) after `h` from (x1, x2), and the time mean of x1 over it."""
    det = a11 * a22 - a12 * a21
    # x* = -A^-1 b
    xs1 = -(a22 * b1 - a12 * b2) / det
    xs2 = -(-a21 * b1 + a11 * b2) / det
    e11, e12, e21, e22 = expm2(a11, a12, a21, a22, h)
    d1 = x1 - xs1
    d2 = x2 - xs2
    x1_new = xs1 + e11 * d1 + e12 * d2
    x2_new = xs2 + e21 * d1 + e22 * d2
    # integral of x over h: x* h + A^-1 (E - I) (x0 - x*)
    y1 = (e11 - 1.0) * d1 + e12 * d2
    y2 = e21 * d1 + (e22 - 1.0) * d2
    return x1_new, x2_new, xs1 + (a22 * y1 - a12 * y2) / det / h


def expm2_batch(
    a11: np.ndarray, a12: float, a21: float, a22: float, h: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Elementwise exp(A h) of 2x2 matrices with real distinct eigenvalues (Sylvester's formula)."""
    tr = a11 + a22
    det = a11 * a22 - a12 * a21
    s = np.sqrt(np.maximum(tr * tr * 0.25 - det, 1e-30))
    l1, l2 = tr * 0.5 + s, tr * 0.5 - s
    e1, e2 = np.exp(l1 * h), np.exp(l2 * h)
    c = 1.0 / (l1 - l2)
    return (
        c * (e1 * (a11 - l2) - e2 * (a11 - l1)),
        c * (e1 - e2) * a12,
        c * (e1 - e2) * a21,
        c * (e1 * (a22 - l2) - e2 * (a22 - l1)),
    )


def step_batch(
    a11: np.ndarray,
    a12: float,
    a21: float,
    a22: float,
    b1: np.ndarray,
    b2: np.ndarray,
    x1: np.ndarray,
    x2: np.ndarray,
    h: np.ndarray,
    with_mean: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """`step` elementwise: (x1, x2) after `h`, and the time mean of x1 over it when `with_mean` (else None)."""
    det = a11 * a22 - a12 * a21
    xs1 = -(a22 * b1 - a12 * b2) / det
    xs2 = -(-a21 * b1 + a11 * b2) / det
    e11, e12, e21, e22 = expm2_batch(a11, a12, a21, a22, h)
    d1, d2 = x1 - xs1, x2 - xs2
    x1_new = xs1 + e11 * d1 + e12 * d2
    x2_new = xs2 + e21 * d1 + e22 * d2
    if not with_mean:
        return x1_new, x2_new, None
    y1 = (e11 - 1.0) * d1 + e12 * d2
    y2 = e21 * d1 + (e22 - 1.0) * d2
    return x1_new, x2_new, xs1 + (a22 * y1 - a12 * y2) / det / h
