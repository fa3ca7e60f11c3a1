"""The layout of the packed arrays the kernels share, and their status codes.

Packed arrays (one argument each, to keep a call cheap):

* ``W`` (a manipulator's): [λ_ref (4), R_f of the end frame in its parent joint (9, row-major),
  support mask (n)], see :func:`~manipquat.kernels.kinematics.kinematics`;
* ``buf`` kinematics: [λ (4), ω_X (3), J̇_X q̇ (3), R (9, row-major), J_X (3 x n, row-major)];
* ``S`` loop state: [the controller's last λ⁺ (4), |λ|, ω0]; the controller's own state: see
  :func:`~manipquat.kernels.law.controller_update`;
* ``P`` parameters: [k, l, body, σ0, ρ_max, K_p, K_d, n, program (17), amax (n), vmax (n),
  lo (n), hi (n), posture (n)]; program = [λ_s (4), λ_s∘n (4), n_Z (3), n_ξ (3), t0, T, Θ] with
  the program sign applied;
* ``R`` record row (N, W): q, q̇, q̈, λ, λ°, ω, ε, |λ|, ω0, flags (3), J (3n).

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
