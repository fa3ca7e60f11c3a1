"""The layout of the packed arrays the kernels share, and their status codes.

Packed arrays (one argument each, to keep a call cheap):

* ``W`` (a manipulator's): [λ_ref (4), R_f of the end frame in its parent joint (9, row-major),
  support mask (n)], see :func:`~manipquat.kernels.kinematics.kinematics`;
* ``buf`` kinematics: [λ (4), ω_X (3), J̇_X q̇ (3), R (9, row-major), J_X (3 x n, row-major)];
* ``S``, ``P``: a controller's state and settings, see :mod:`.controller_layout` (the fused
  loops run the controller's own update on them); their program (17) = [λ_s (4), λ_s∘n (4),
  n_Z (3), n_ξ (3), t0, T, Θ] with the program sign applied;
* ``M`` a manipulator's solve settings [σ0, ρ_max, K_p, K_d, posture (n)]; ``L`` its joint
  limits [a_max (n), v_max (n), q_lo (n), q_hi (n)], see :mod:`.limits`;
* ``R`` record row of the fused loops (:mod:`.loop`, :mod:`.rigid`): q, q̇, q̈, λ, λ°, ω, ε,
  |λ|, ω0, flags (3), then J_X (3n) for a manipulator.

Status codes: every kernel returns :data:`OK` (or a negative informational code) on success and a
positive code naming what failed; the Python side maps each to our exception.
"""

#: success
OK = -1
#: success with σ_min(J) < σ0: the solve was damped (solve kernels)
DAMPED = -2
#: success, and the controller's runaway test fired: a recovery is due (controller_update)
RECOVERY_DUE = -2
#: an input the kernel refuses (non-finite, out of range): the reference path explains it
BAD_INPUT = 1
#: the controller state became non-finite or |λ| <= 0
NONFINITE_STATE = 2
#: det J = 0 with damping off
SINGULAR_JACOBIAN = 3
#: a non-finite joint state or simulation state
NONFINITE_JOINTS = 4
#: J Jᵀ + ρ² I is singular (damping 0)
SINGULAR_SOLVE = 5
