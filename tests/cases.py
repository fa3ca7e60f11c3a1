"""Reference cases shared by the tests: program motions, initial errors, gains.

Kept in one module (STYLE.md §9) so every test speaks about the same cases.
"""

from __future__ import annotations

import math

import numpy as np

from manipquat import quaternion as Q
from manipquat.programs import (
    ConstantOrientation,
    PlaneEulerTurn,
    RotationChain,
    Sinusoid,
    precessing_spin,
)

#: k = 4, l = 8: ζ = 0.5, ω_n = 2 rad/s (docs/equations.md §3).
K, L = 4.0, 8.0

#: Stable quaternion gains (checked by validate_gains in the tests that use them).
K_QUAT = np.array([4.0, 0.5, -0.3, 0.2])
L_QUAT = np.array([8.0, 1.0, 0.5, -0.5])

#: Start orientation of most runs: 63° about a tilted axis.
LAM0 = Q.from_axis_angle(np.array([1.0, -1.0, 0.5]), np.deg2rad(63.0))

#: Initial body-rate error [rad/s] (docs/equations.md §3 uses (0.3, −0.5, 0.2)).
OMEGA0 = np.array([0.3, -0.5, 0.2])


def programs() -> dict[str, object]:
    """Three program motions: a fixed-axis turn and two with time-varying axes."""
    return {
        "euler_turn": PlaneEulerTurn.about_axis([0.2, 0.3, 1.0], 2.0, 3.0, t0=0.5),
        "precessing_spin": precessing_spin(1.3, 0.7, 0.6, tilt_axis=[1.0, 1.0, 0.0]),
        # docs/equations.md §3: exp(a θ1/2)∘exp(b θ2/2), θ1 = 0.8t + 0.5 sin 0.7t, θ2 = 0.4 sin(1.3t + 0.2)
        "paper_chain": RotationChain(
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [Sinusoid(0.5, 0.7, rate=0.8), Sinusoid(0.4, 1.3, 0.2)],
        ),
        "hold": ConstantOrientation(Q.from_axis_angle([0.0, 1.0, 0.0], 0.4)),
    }


#: Large-error cases: error angle [deg] about a generic axis (docs/equations.md §5).
LARGE_ANGLES_DEG = (179.9, 180.0, 180.1)
LARGE_AXIS = np.array([0.3, -0.8, 0.52])


def bias_steady_angle(b, k: float, l: float) -> float:
    """Steady error angle [rad] under a constant gyro bias b [rad/s] (docs/robustness.md, B).

    Equilibrium of the body law with the body at rest and the gyro reading b:
    vect(λ̄⁺∘λ°) = (k|λ|/(2l)) b and scal(λ̄⁺∘λ°) = |λ|(1 − |b|²/(2l)), so
    tan(θ/2) = (k|b|/(2l)) / (1 − |b|²/(2l)).
    """
    nb = float(np.linalg.norm(b))
    return 2.0 * math.atan2(k * nb / (2.0 * l), 1.0 - nb * nb / (2.0 * l))
