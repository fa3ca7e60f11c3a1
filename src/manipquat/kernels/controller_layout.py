"""The layout of an OrientationController's packed arrays: state ``S`` and parameters ``P``.

``S`` (float64, :data:`S_LEN`) is the only copy of the controller's state. The update kernels of
:mod:`.law` and the controller's Python code (:mod:`manipquat.control`) read and write it at
these offsets; the controller's ``state``, ``health``, ``last`` and ``error`` are views of it.
``P`` (:data:`P_LEN`) holds the settings the kernels read: [k, l, body, ω0 limit, |λ| limit,
recovery, OMEGA_MAX, DT_MAX, program (17, see :mod:`.layout`, program sign applied), active,
|λ| limit from above, clock step limit, |ε| runaway limit].

A plain module of integers (no numba), so that the controller can use the offsets without
loading the compiler.
"""

# ---- S: the state (the offset of each entry; vectors take the following slots) --------------
#: λ⁺ (4): unit, sign-continuous; the last measured one (or the strapdown-integrated one)
LAM = 0
#: |λ|, the paper's scalar λ (tensor)
TEN = 4
#: ω0 [1/s]
W0 = 5
#: t of the last update [s] (−inf before any reset; t0 after a reset)
T_LAST = 6
#: the smallest |λ| at an update since the reset
MIN_TEN = 7
#: t the states belong to [s] (t + h of the last update, or the reset time)
T_STATE = 8
#: the program sign s: +1 or −1; 0 before the first reset
SIGN = 9
#: a recovery is due at the next update: :data:`PENDING_NONE`, ``_RUNAWAY`` or ``_NONFINITE``
PENDING = 10
#: ω0 and |λ| when the runaway was detected (the recovery's reason quotes them)
PEND_W0 = 11
PEND_TEN = 12
#: 1: the last update was saturated or held, the next clean one re-anchors the closed form
REANCHOR = 13
#: 1: reset without ω; an update at the reset time resets again with its ω
NO_OMEGA = 14
#: flags of the last update (1.0 = true): ε saturated, measurement rejected, recovered
SATURATED = 15
REJECTED = 16
RECOVERED = 17
#: the last update's hold h [s]; 0 when there was none since the last reset or recovery
HOLD = 18
#: the last update at t: error μ (or μ*) (4), ε (3), ω (3), λ⁺ (4), |λ|, ω0, ω0'
MU = 19
EPS = 23
OM = 26
LAM_T = 29
TEN_T = 33
W0_T = 34
RATE = 35
#: 1: PRED holds the gate's prediction for the next sample (unit λ⁺ (4), ω (3)); 0: derive it
PRED_OK = 36
PRED = 37
#: the reset (or recovery) time and the error there (μ0 (4), μ0' (4))
T0 = 44
MU0 = 45
DMU0 = 49
#: the anchor of the closed form health.deviation compares with: time, μ_a (4), μ_a' (4)
TA = 53
MUA = 54
DMUA = 58
#: length of S
S_LEN = 62

#: values of S[PENDING]
PENDING_NONE = 0.0
PENDING_RUNAWAY = 1.0
PENDING_NONFINITE = 2.0
#: the tolerant gate re-acquires on the measurement (control.gate.Reacquirer)
PENDING_REACQUIRE = 3.0
#: the clock is re-acquired after a pause beyond max_time_gap (control.reference)
PENDING_CLOCK = 4.0

# ---- P: the parameters ------------------------------------------------------------------------
P_K = 0
P_L = 1
P_BODY = 2
P_W0_LIMIT = 3
P_TEN_LIMIT = 4
P_RECOVERY = 5
P_OMEGA_MAX = 6
P_DT_MAX = 7
#: the 17 program floats (kernels.layout), sign applied
P_PROGRAM = 8
#: 1: the settings let the kernel run update() (scalar gains, measured λ⁺, tensor states, no
#: eps_limit, on_bad_measurement="raise", fast=True); 0: every update takes the reference path
P_ACTIVE = 25
#: runaway threshold on |λ| from above (the stiffness l/|λ| lost)
P_TEN_MAX = 26
#: the largest step t − t_last the clock may take in one update [s]
P_TIME_GAP = 27
#: the |ε| above which a command is a runaway, not a command [rad/s²]
P_EPS_RUNAWAY = 28
P_LEN = 29
#: length of the caller-evaluated program of :func:`controller_update_given` (3 x 16)
G_LEN = 48
