"""Dormand–Prince 5(4) coefficients and dense output (Dormand & Prince 1980;
dense output of order 4 as in Hairer, Nørsett & Wanner, *Solving ODEs I*, II.6,
in the polynomial form used by SciPy's ``RK45``).

Only coefficient tables and two tiny compiled helpers live here; the stepping
loops are in :mod:`squidflow.transport.integrator`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

ORDER = 5  # order of the propagated solution
ERROR_ORDER = 4  # order of the embedded error estimator
N_STAGES = 6

C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
A = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [1 / 5, 0.0, 0.0, 0.0, 0.0],
        [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
        [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
        [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
        [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    ]
)
B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
# error weights for the 7 stages (the 7th is f(t + h, y_new), first-same-as-last)
E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
# dense output: y(t0 + θh) = y0 + h Σ_i K_i Σ_j P[i, j] θ^(j+1)
P = np.array(
    [
        [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
        [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ]
)

# step-size control (Hairer's defaults, as in SciPy)
SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0


@nb.njit(inline="always", cache=True)
def dense_coefficients(K, h, Q):
    """Q[d, j] = h Σ_i K[i, d] P[i, j] for a 2-D state (K is (7, 2), Q is (2, 4))."""
    for d in range(2):
        for j in range(4):
            s = 0.0
            for i in range(7):
                s += K[i, d] * P[i, j]
            Q[d, j] = h * s


@nb.njit(inline="always", cache=True)
def dense_eval(x0, y0, Q, theta):
    """Position at fraction ``theta`` ∈ [0, 1] of a step from the dense coefficients."""
    t2 = theta * theta
    t3 = t2 * theta
    t4 = t3 * theta
    x = x0 + Q[0, 0] * theta + Q[0, 1] * t2 + Q[0, 2] * t3 + Q[0, 3] * t4
    y = y0 + Q[1, 0] * theta + Q[1, 1] * t2 + Q[1, 2] * t3 + Q[1, 3] * t4
    return x, y
