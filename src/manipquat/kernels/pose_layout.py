"""The layout of a PoseController's packed arrays: state ``S``, parameters ``P``, program ``G``.

The four arrays ``S``, ``P``, ``G``, ``PR`` are views of one array ``C`` (offsets :data:`C_S`,
:data:`C_P`, :data:`C_G`, :data:`C_PR`), so a kernel takes the whole controller as one argument.

``S`` (float64, :data:`S_LEN`) is the only copy of a
:class:`~manipquat.control.pose.PoseController`'s state; the kernels of :mod:`.pose_law` and the
controller's Python code read and write it at these offsets. ``P`` (:data:`P_LEN`) holds the
gains and settings the kernels read. ``G`` holds the program at t, t + h/2 and t + h,
:data:`G_STRIDE` floats each: [λ° (4, program sign applied), r° (3), ω°_Z (3), v°_Z (3),
ε°_Z (3), a°_Z (3)].

A plain module of integers (no numba).
"""

# ---- S ------------------------------------------------------------------------------------------
#: λ⁺ (4): unit, sign-continuous, the last measured one
LAM = 0
#: the dual tensor T = (t, t_s) (2)
TEN = 4
#: W0 = (ω0, v0) (2) [1/s, m/s]
W0 = 6
#: t of the last update (−inf before a reset; t0 after it), t the states belong to [s]
T_LAST = 8
T_STATE = 9
#: the program sign s (+1 or −1; 0 before the first reset)
SIGN = 10
#: the last update's hold h [s] (0: no update since the reset or recovery)
HOLD = 11
#: the smallest real part t of T at an update since the reset
MIN_TEN = 12
#: a recovery is due at the next update (1.0), or not (0.0)
PENDING = 13
#: flags of the last update: the command was scaled down, the sample replaced, recovered
SATURATED = 14
REJECTED = 15
RECOVERED = 16
#: 1: the last update was saturated or held; the next clean one re-anchors the closed form
REANCHOR = 17
#: the last update at t: the error M (or M*) (8), the command [ε, a] (6), the state rates (4)
ERR = 18
CMD = 26
RATE = 32
#: the prediction for t + h under the held command: λ⁺ (4), r (3), ω (3), v (3)
PRED = 36
#: the reset (or recovery) time and the error there: M0 (8), M0' (8)
T0 = 49
ERR0 = 50
DERR0 = 58
#: the anchor of the closed form the health compares with: time, M_a (8), M_a' (8)
TA = 66
ERRA = 67
DERRA = 75
S_LEN = 83

# ---- P ------------------------------------------------------------------------------------------
#: component gains: real-part (k, l), dual-part (k, l), and the dual parts k', l' of dual-number
#: gains: Y = (k_r X' + l_r X) + s (k_p X'_s + k' X' + l_p X_s + l' X) for X = M − 1
P_KR = 0
P_LR = 1
P_KP = 2
P_LP = 3
P_KD = 4
P_LD = 5
#: dual-quaternion gains K (8), L (8), used when P[P_DQ] = 1 (left in the body law, right in the
#: inertial law)
P_KQ = 6
P_LQ = 14
P_DQ = 22
#: 1: body law (4.1), 0: inertial law (4.2)
P_BODY = 23
P_W0_LIMIT = 24
P_TEN_LIMIT = 25
P_RECOVERY = 26
P_OMEGA_MAX = 27
P_DT_MAX = 28
#: 1: the kernels evaluate the program themselves from PR (a line move or a hold), 0: G is filled
#: by the caller at t, t + h/2, t + h
P_NATIVE = 29
#: runaway threshold on the real part t of T from above (``tensor_max``)
P_TEN_MAX = 30
#: the largest step t − t_last the clock may take in one update [s] (``max_time_gap``)
P_TIME_GAP = 31
#: |ε| [rad/s²] and |a| [m/s²] above which a law output is a runaway, not a command
#: (``eps_runaway``, ``acc_runaway``)
P_EPS_RUNAWAY = 32
P_ACC_RUNAWAY = 33
#: the largest |v| [m/s] and |r| [m] of a measurement the kernels take (V_MAX, POS_MAX)
P_V_MAX = 34
P_POS_MAX = 35
P_LEN = 36

# ---- G ------------------------------------------------------------------------------------------
G_STRIDE = 19
G_LEN = 3 * G_STRIDE

# ---- PR: a program the kernels evaluate themselves (a line move or a hold) ----------------------
#: [unused (8), the turn's 17 floats (kernels.layout, sign applied), r_s (3), d (3)]
PR_TURN = 8
PR_START = 25
PR_DELTA = 28
PR_LEN = 31

# ---- C: the four arrays of a controller, one after the other (one kernel argument) -------------
C_S = 0
C_P = C_S + S_LEN
C_G = C_P + P_LEN
C_PR = C_G + G_LEN
C_LEN = C_PR + PR_LEN
