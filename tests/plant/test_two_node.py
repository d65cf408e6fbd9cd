"""The exact two-node solution: the kernel's numba scalar `step` and the identification's numpy `step_batch`
agree (1e-9 relative) on random rooms, sub-steps and sample intervals, and match scipy's expm."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from plant import two_node

N = 400


def _rooms(seed: int) -> dict[str, np.ndarray]:
    """Random physical rooms as the kernel and the grey box build them: air node C_a 50-5000 kJ/K, mass
    1e4-1e6 kJ/K, conductance 0.5-50 kW/K, coil + envelope 1-150 kW/K, sub-steps to sample gaps (10-3600 s)."""
    rng = np.random.default_rng(seed)
    ca, cm = rng.uniform(50.0, 5000.0, N), 10.0 ** rng.uniform(4.0, 6.0, N)
    k, g = rng.uniform(0.5, 50.0, N), rng.uniform(1.0, 150.0, N)
    q_air, q_mass = rng.uniform(0.0, 3000.0, N), rng.uniform(0.0, 300.0, N)  # kW into each node incl. g T
    return {
        "a11": -(k + g) / ca,
        "a12": k / ca,
        "a21": k / cm,
        "a22": -k / cm,
        "b1": q_air / ca,
        "b2": q_mass / cm,
        "x1": rng.uniform(15.0, 40.0, N),
        "x2": rng.uniform(15.0, 40.0, N),
        "h": 10.0 ** rng.uniform(1.0, np.log10(3600.0), N),
    }


def _batch(r: dict[str, np.ndarray], i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """`step_batch` with the grey box's shapes: one room's scalars, one element of arrays."""
    one = {n: np.array([r[n][i]]) for n in ("a11", "b1", "b2", "x1", "x2", "h")}
    return two_node.step_batch(
        one["a11"], float(r["a12"][i]), float(r["a21"][i]), float(r["a22"][i]),
        one["b1"], one["b2"], one["x1"], one["x2"], one["h"], with_mean=True,
    )  # fmt: skip


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scalar_and_batch_solvers_agree(seed: int) -> None:
    r = _rooms(seed)
    worst = 0.0
    for i in range(N):
        args = [float(r[n][i]) for n in ("a11", "a12", "a21", "a22", "b1", "b2", "x1", "x2", "h")]
        x1, x2, mean = two_node.step(*args)
        b1, b2, bmean = _batch(r, i)
        assert bmean is not None
        for s, b in ((x1, b1[0]), (x2, b2[0]), (mean, bmean[0])):
            worst = max(worst, abs(s - b) / max(abs(s), 1.0))
        e_s = np.array(two_node.expm2(*args[:4], args[8]))
        e_b = np.array(
            [v[0] for v in two_node.expm2_batch(np.array([args[0]]), *args[1:4], np.array([args[8]]))]
        )
        assert np.allclose(e_s, e_b, rtol=1e-9, atol=1e-12), (i, e_s, e_b)
    assert worst < 1e-9, worst


def test_both_match_scipy_expm_and_the_steady_state() -> None:
    r = _rooms(3)
    for i in range(0, N, 7):
        a = np.array([[r["a11"][i], r["a12"][i]], [r["a21"][i], r["a22"][i]]])
        b = np.array([r["b1"][i], r["b2"][i]])
        x0, h = np.array([r["x1"][i], r["x2"][i]]), float(r["h"][i])
        xs = -np.linalg.solve(a, b)
        want = xs + expm(a * h) @ (x0 - xs)
        got = two_node.step(
            *(float(r[n][i]) for n in ("a11", "a12", "a21", "a22", "b1", "b2", "x1", "x2", "h"))
        )
        assert np.allclose(got[:2], want, rtol=1e-9), (i, got, want)
        # the time mean from the integral of exp(A t) over [0, h] (Van Loan: a block of one 4x4 expm)
        block = np.zeros((4, 4))
        block[:2, :2], block[:2, 2:] = a, np.eye(2)
        integral = expm(block * h)[:2, 2:]
        assert got[2] == pytest.approx(xs[0] + (integral @ (x0 - xs))[0] / h, rel=1e-9)
    # a long interval reaches the steady state x* = -A^-1 b
    x1, x2, _ = two_node.step(-0.01, 0.005, 1e-4, -1e-4, 0.1, 0.001, 20.0, 20.0, 1e7)
    xs = -np.linalg.solve(np.array([[-0.01, 0.005], [1e-4, -1e-4]]), np.array([0.1, 0.001]))
    assert (x1, x2) == pytest.approx(tuple(xs), rel=1e-9)


def test_the_scalar_solver_handles_equal_eigenvalues() -> None:
    """No equipment coupling and equal node rates: the kernel's limit branch, exp(a h) on the diagonal."""
    e = two_node.expm2(-0.01, 0.0, 0.0, -0.01, 300.0)
    assert e == pytest.approx((np.exp(-3.0), 0.0, 0.0, np.exp(-3.0)), rel=1e-12)
