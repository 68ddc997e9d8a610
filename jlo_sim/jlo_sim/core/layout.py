"""Layouts of the plant kernel's flat vectors: parameters ``P_*`` (built by ``plant.kernel_data``),
state ``X_*`` and outputs ``Y_*``, and the limit bits of ``Y_FLAGS`` (moved out of ``kernel.py``,
which re-exports every name: ``kernel.P_DT`` etc.).

Each layout is the list of its names in order, with their sizes (:class:`FlatLayout`): the offsets
are counted, never numbered by hand, and ``check`` confirms at import that every name is bound to
its own offset. numba reads these module-level ints as compile-time constants."""

from __future__ import annotations

from jlo_msgs_py.flat_layout import FlatLayout

from jlo_msgs_py import topics as _topics

# ---- flat parameter vector layout --------------------------------------------------------
_P = FlatLayout("P_")
P_DT = _P.add("P_DT")  # physics sub-step [s]
P_SUBSTEPS = _P.add("P_SUBSTEPS")
P_CONTROL_PERIOD = _P.add("P_CONTROL_PERIOD")  # [s]
P_CONNECTED = _P.add("P_CONNECTED")  # 1 connected, 0 disconnected (Ch. 3)
P_ACC_MAX = _P.add("P_ACC_MAX")
P_VEL_MAX = _P.add("P_VEL_MAX")
P_POS_MIN = _P.add("P_POS_MIN")
P_POS_MAX = _P.add("P_POS_MAX")
P_TF_ORDER = _P.add("P_TF_ORDER")  # 2 or 3
P_TF_A_TOP = _P.add("P_TF_A_TOP")  # coefficient of x1 in x1' (a1 for Eq. 3.4, a2 for Eq. 3.5)
P_TF_B_TOP = _P.add("P_TF_B_TOP")  # coefficient of u in x1'
P_INERTIA = _P.add("P_INERTIA")
P_DAMPING = _P.add("P_DAMPING")
P_LAMBDA = _P.add("P_LAMBDA")
P_CABLE_MASS = _P.add("P_CABLE_MASS")
P_GRAVITY = _P.add("P_GRAVITY")
P_KT = _P.add("P_KT")
P_TAU_MAX = _P.add("P_TAU_MAX")
P_SPRING_MODEL = _P.add("P_SPRING_MODEL")  # 0 power law (Eq. 4.3), 1 polynomial (Eq. 4.1)
P_SPRING_K = _P.add("P_SPRING_K")
P_SPRING_P = _P.add("P_SPRING_P")
P_SPRING_POLY = _P.add("P_SPRING_POLY", 5)
P_LOAD_MODEL = _P.add("P_LOAD_MODEL")  # 0 polynomial (Eq. 4.2), 1 power law (Eq. 4.4), 2 none
P_LOAD_POLY = _P.add("P_LOAD_POLY", 5)
P_LOAD_K = _P.add("P_LOAD_K")
P_LOAD_P = _P.add("P_LOAD_P")
P_LOAD_XMAX = _P.add("P_LOAD_XMAX")
P_GEO_A = _P.add("P_GEO_A")
P_GEO_B = _P.add("P_GEO_B")
P_GEO_ALPHA = _P.add("P_GEO_ALPHA")
P_GEO_BETA = _P.add("P_GEO_BETA")
P_FR_A0 = _P.add("P_FR_A0")
P_FR_A1 = _P.add("P_FR_A1")
P_FR_A2 = _P.add("P_FR_A2")
P_FR_V0 = _P.add("P_FR_V0")
P_STRIDE = _P.add("P_STRIDE")
P_PHASE_OFFSET = _P.add("P_PHASE_OFFSET")
P_GAIT_LOCKED = _P.add("P_GAIT_LOCKED")
P_NOISE_ON = _P.add("P_NOISE_ON")
P_NOISE_STD = _P.add("P_NOISE_STD")
P_NOISE_OFFSET = _P.add("P_NOISE_OFFSET")
P_ENC_MOTOR = _P.add("P_ENC_MOTOR")
P_ENC_ANKLE = _P.add("P_ENC_ANKLE")
P_SEED = _P.add("P_SEED")  # seed as float (< 2^53, exactly representable); see noise below
P_TF_A_MID = _P.add("P_TF_A_MID")  # coefficient of x1 in x2' (a1 of the expanded Eq. 3.5 denominator; 0 for Eq. 3.4)
P_TF_B_MID = _P.add("P_TF_B_MID")  # coefficient of u in x2' (b1 of the Eq. 3.5 numerator; 0 for Eq. 3.4)
P_TORQUE_MARGIN = _P.add("P_TORQUE_MARGIN")  # bound of |tau_m - I_c theta_m''| over reachable states [Nm] (plant.py)
P_CONTROL_PERIOD_NS = _P.add("P_CONTROL_PERIOD_NS")  # control period [ns] (an integer, exact as a float)
P_LOAD_RATIO = _P.add("P_LOAD_RATIO")  # load.transmission_ratio: share of r*theta_e that deflects the spring
# the entraining wearer (wearer.py; the preferred stride period is P_STRIDE)
P_W_ON = _P.add("P_W_ON")  # 1 gait.mode entraining, else 0
P_W_COUPLING = _P.add("P_W_COUPLING")  # wearer.coupling_per_nm_s [cycles / (N m s)]
P_W_ADVANCE = _P.add("P_W_ADVANCE")  # wearer.prc_advance_phase
P_W_DELAY = _P.add("P_W_DELAY")  # wearer.prc_delay_phase
P_W_RATIO = _P.add("P_W_RATIO")  # wearer.prc_delay_ratio
P_W_KAPPA = _P.add("P_W_KAPPA")  # wearer.prc_concentration
P_W_NOISE = _P.add("P_W_NOISE")  # wearer.stride_noise_cv
P_W_SEED = _P.add("P_W_SEED")  # wearer.seed as float (< 2^53)
# software endstops brake at the acceleration limit (1) or clamp in one sub-step (0, thesis).
P_POS_LIMIT_DECEL = _P.add("P_POS_LIMIT_DECEL")
# motor.acceleration_limit_mode (0 motion, 1 command_derivative) and, for the latter, the
# state shift Ad^-1 Gamma e2 of a unit constant input on x2' (4 entries; see step_cycle).
P_ACC_MODE = _P.add("P_ACC_MODE")
P_ACC_SHIFT = _P.add("P_ACC_SHIFT", 4)
# sensors.*_velocity_filter_hz as the first-order low-pass's per-cycle gain 1 - exp(-2 pi f_c T)
# (1 = no filter) of the velocities measured from the quantized encoders (sensors on, counts > 0)
P_VFILT_MOTOR = _P.add("P_VFILT_MOTOR")
P_VFILT_ANKLE = _P.add("P_VFILT_ANKLE")
N_PARAMS = _P.end()
_P.check(globals())

# ---- state vector layout ----------------------------------------------------------------------
_X = FlatLayout("X_")
X_THETA_M = _X.add("X_THETA_M")  # motor position [rad]
X_DRIVE = _X.add("X_DRIVE", 3)  # the drive's states x1, x2, x3 (x1 = motor velocity; kernel: x[1..3])
# the entraining wearer's oscillator (unused, 0, in the other gait modes)
X_PHASE = _X.add("X_PHASE")  # gait phase [0, 1)
X_STRIDE = _X.add("X_STRIDE")  # stride index (heel strikes since t = 0)
X_OMEGA = _X.add("X_OMEGA")  # intrinsic stride frequency of the current stride [1/s]
X_HEEL_STRIKE = _X.add("X_HEEL_STRIKE")  # time of the latest heel strike [s] (virtual, <= 0, before the first)
X_STRIDE_PERIOD = _X.add("X_STRIDE_PERIOD")  # duration of the latest completed stride [s] (T0 before the first)
X_RATE = _X.add("X_RATE")  # phase rate at the end of the previous cycle [1/s] (with the torque delivered then)
# the rate-limited copy of the command that the numerator's derivative path sees in
# acceleration_limit_mode 'command_derivative' (0 otherwise)
X_UR = _X.add("X_UR")
# The measured velocities with sensors on (encoder counts > 0; kernel._encoder): motor: the previous
# cycle's quantization error and its filtered rate; ankle: the previous count and the filtered count
# difference per cycle (0 otherwise)
X_ENC_M = _X.add("X_ENC_M")
X_VEL_M = _X.add("X_VEL_M")
X_ENC_E = _X.add("X_ENC_E")
X_VEL_E = _X.add("X_VEL_E")
N_STATE = _X.end()
_X.check(globals())

# ---- output vector layout (end of a cycle) ----------------------------------------------------
# The first N_MEAS entries are what the controller sees on /jlo/state, in that order.
_Y = FlatLayout("Y_")
Y_THETA_M = _Y.add("Y_THETA_M")  # measured motor position [rad]
Y_THETA_E = _Y.add("Y_THETA_E")  # measured ankle angle [rad]
Y_DTHETA_M = _Y.add("Y_DTHETA_M")  # motor velocity [rad/s] (sensors on: from the quantized encoder, filtered)
Y_DTHETA_E = _Y.add("Y_DTHETA_E")  # ankle velocity [rad/s] (sensors on: from the quantized encoder, filtered)
Y_TAU_M = _Y.add("Y_TAU_M")  # motor torque, Eq. 2.4 [Nm]
Y_TAU_S = _Y.add("Y_TAU_S")  # loadcell spring torque, Eq. 4.6 (+ sensor model) [Nm]
Y_U_APPLIED = _Y.add("Y_U_APPLIED")  # velocity setpoint the drive applied over the cycle [rad/s]
Y_ACCEL = _Y.add("Y_ACCEL")  # motor acceleration [rad/s^2]
Y_CURRENT = _Y.add("Y_CURRENT")  # motor current, Eq. 2.7 [A]
Y_TAU_SM = _Y.add("Y_TAU_SM")  # motor-side spring torque r F_s,m [Nm]
Y_TAU_SE = _Y.add("Y_TAU_SE")  # load-side (wearer) torque r F_s,e [Nm]
Y_R = _Y.add("Y_R")  # moment arm, Eq. 5.5 [m]
Y_FRICTION = _Y.add("Y_FRICTION")  # Bowden cable friction, Eq. B.3 [N]
Y_PHASE = _Y.add("Y_PHASE")  # gait phase [0, 1)
Y_FLAGS = _Y.add("Y_FLAGS")  # limit bits active during the cycle (jlo_msgs_py.topics.LIMIT_*)
Y_STRIDE = _Y.add("Y_STRIDE")  # stride index
Y_TAU_S_TRUE = _Y.add("Y_TAU_S_TRUE")  # spring torque without sensor model [Nm]
Y_THETA_M_TRUE = _Y.add("Y_THETA_M_TRUE")
Y_THETA_E_TRUE = _Y.add("Y_THETA_E_TRUE")
Y_DDTHETA_E = _Y.add("Y_DDTHETA_E")  # ankle acceleration [rad/s^2]
Y_STRIDE_PERIOD = _Y.add("Y_STRIDE_PERIOD")  # duration of the latest completed stride [s] (nan: ankle locked)
Y_HEEL_STRIKE = _Y.add("Y_HEEL_STRIKE")  # time of the latest heel strike [s]
N_OUT = _Y.end()
_Y.check(globals())
N_MEAS = Y_TAU_S + 1  # Y_THETA_M .. Y_TAU_S

# Limit bits of Y_FLAGS: the topic contract's values (one source of truth).
LIMIT_ACCELERATION = _topics.LIMIT_ACCELERATION
LIMIT_VELOCITY = _topics.LIMIT_VELOCITY
LIMIT_POSITION = _topics.LIMIT_POSITION
LIMIT_TORQUE = _topics.LIMIT_TORQUE
LIMIT_LOAD_MODEL_RANGE = _topics.LIMIT_LOAD_MODEL_RANGE
