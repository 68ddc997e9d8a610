"""Layouts of the plant kernel's flat vectors: parameters ``P_*`` (built by ``plant.kernel_data``),
state ``X_*`` and outputs ``Y_*``, and the limit bits of ``Y_FLAGS`` (moved out of ``kernel.py``,
which re-exports every name: ``kernel.P_DT`` etc. keep working)."""

from __future__ import annotations

from jlo_msgs_py import topics as _topics

# ---- flat parameter vector layout --------------------------------------------------------
P_DT = 0  # physics sub-step [s]
P_SUBSTEPS = 1
P_CONTROL_PERIOD = 2  # [s]
P_CONNECTED = 3  # 1 connected, 0 disconnected (Ch. 3)
P_ACC_MAX = 4
P_VEL_MAX = 5
P_POS_MIN = 6
P_POS_MAX = 7
P_TF_ORDER = 8  # 2 or 3
P_TF_A_TOP = 9  # coefficient of x1 in x1' (a1 for Eq. 3.4, a2 for Eq. 3.5)
P_TF_B_TOP = 10  # coefficient of u in x1'
P_INERTIA = 11
P_DAMPING = 12
P_LAMBDA = 13
P_CABLE_MASS = 14
P_GRAVITY = 15
P_KT = 16
P_TAU_MAX = 17
P_SPRING_MODEL = 18  # 0 power law (Eq. 4.3), 1 polynomial (Eq. 4.1)
P_SPRING_K = 19
P_SPRING_P = 20
P_SPRING_POLY = 21  # 5 entries
P_LOAD_MODEL = 26  # 0 polynomial (Eq. 4.2), 1 power law (Eq. 4.4), 2 none
P_LOAD_POLY = 27  # 5 entries
P_LOAD_K = 32
P_LOAD_P = 33
P_LOAD_XMAX = 34
P_GEO_A = 35
P_GEO_B = 36
P_GEO_ALPHA = 37
P_GEO_BETA = 38
P_FR_A0 = 39
P_FR_A1 = 40
P_FR_A2 = 41
P_FR_V0 = 42
P_STRIDE = 43
P_PHASE_OFFSET = 44
P_GAIT_LOCKED = 45
P_NOISE_ON = 46
P_NOISE_STD = 47
P_NOISE_OFFSET = 48
P_ENC_MOTOR = 49
P_ENC_ANKLE = 50
P_SEED = 51  # seed as float (< 2^53, exactly representable); see noise below
P_TF_A_MID = 52  # coefficient of x1 in x2' (a1 of the expanded Eq. 3.5 denominator; 0 for Eq. 3.4)
P_TF_B_MID = 53  # coefficient of u in x2' (b1 of the Eq. 3.5 numerator; 0 for Eq. 3.4)
P_TORQUE_MARGIN = 54  # bound of |tau_m - I_c theta_m''| over all reachable states [Nm] (plant.py)
P_CONTROL_PERIOD_NS = 55  # control period [ns] (an integer, exact as a float)
P_LOAD_RATIO = 56  # load.transmission_ratio: share of r*theta_e that deflects the spring
# issue 12: the entraining wearer (wearer.py; the preferred stride period is P_STRIDE)
P_W_ON = 57  # 1 gait.mode entraining, else 0
P_W_COUPLING = 58  # wearer.coupling_per_nm_s [cycles / (N m s)]
P_W_ADVANCE = 59  # wearer.prc_advance_phase
P_W_DELAY = 60  # wearer.prc_delay_phase
P_W_RATIO = 61  # wearer.prc_delay_ratio
P_W_KAPPA = 62  # wearer.prc_concentration
P_W_NOISE = 63  # wearer.stride_noise_cv
P_W_SEED = 64  # wearer.seed as float (< 2^53)
# Issue 9: software endstops brake at the acceleration limit (1) or clamp in one sub-step (0, thesis).
P_POS_LIMIT_DECEL = 65
# issue 11: motor.acceleration_limit_mode (0 motion, 1 command_derivative) and, for the latter, the
# state shift Ad^-1 Gamma e2 of a unit constant input on x2' (4 entries; see step_cycle).
P_ACC_MODE = 66
P_ACC_SHIFT = 67
# sensors.*_velocity_filter_hz as the first-order low-pass's per-cycle gain 1 - exp(-2 pi f_c T)
# (1 = no filter) of the velocities measured from the quantized encoders (sensors on, counts > 0)
P_VFILT_MOTOR = 71
P_VFILT_ANKLE = 72
N_PARAMS = 73

# ---- state vector layout ----------------------------------------------------------------------
X_THETA_M = 0  # motor position [rad]; x[1..3]: the drive's states (x1 = motor velocity)
# issue 12: the entraining wearer's oscillator (unused, 0, in the other gait modes)
X_PHASE = 4  # gait phase [0, 1)
X_STRIDE = 5  # stride index (heel strikes since t = 0)
X_OMEGA = 6  # intrinsic stride frequency of the current stride [1/s]
X_HEEL_STRIKE = 7  # time of the latest heel strike [s] (virtual, <= 0, before the first)
X_STRIDE_PERIOD = 8  # duration of the latest completed stride [s] (T0 before the first)
X_RATE = 9  # phase rate at the end of the previous cycle [1/s] (with the torque delivered then)
# issue 11: the rate-limited copy of the command that the numerator's derivative path sees in
# acceleration_limit_mode 'command_derivative' (0 otherwise)
X_UR = 10
# The measured velocities with sensors on (encoder counts > 0; kernel._encoder): motor: the previous
# cycle's quantization error and its filtered rate; ankle: the previous count and the filtered count
# difference per cycle (0 otherwise)
X_ENC_M = 11
X_VEL_M = 12
X_ENC_E = 13
X_VEL_E = 14
N_STATE = 15

# ---- output vector layout (end of a cycle) ----------------------------------------------------
# The first six entries are what the controller sees on /jlo/state, in that order.
Y_THETA_M = 0  # measured motor position [rad]
Y_THETA_E = 1  # measured ankle angle [rad]
Y_DTHETA_M = 2  # motor velocity [rad/s] (sensors on: from the quantized encoder, filtered)
Y_DTHETA_E = 3  # ankle velocity [rad/s] (sensors on: from the quantized encoder, filtered)
Y_TAU_M = 4  # motor torque, Eq. 2.4 [Nm]
Y_TAU_S = 5  # loadcell spring torque, Eq. 4.6 (+ sensor model) [Nm]
Y_U_APPLIED = 6  # velocity setpoint the drive applied over the cycle [rad/s]
Y_ACCEL = 7  # motor acceleration [rad/s^2]
Y_CURRENT = 8  # motor current, Eq. 2.7 [A]
Y_TAU_SM = 9  # motor-side spring torque r F_s,m [Nm]
Y_TAU_SE = 10  # load-side (wearer) torque r F_s,e [Nm]
Y_R = 11  # moment arm, Eq. 5.5 [m]
Y_FRICTION = 12  # Bowden cable friction, Eq. B.3 [N]
Y_PHASE = 13  # gait phase [0, 1)
Y_FLAGS = 14  # limit bits active during the cycle (jlo_msgs_py.topics.LIMIT_*)
Y_STRIDE = 15  # stride index
Y_TAU_S_TRUE = 16  # spring torque without sensor model [Nm]
Y_THETA_M_TRUE = 17
Y_THETA_E_TRUE = 18
Y_DDTHETA_E = 19  # ankle acceleration [rad/s^2]
Y_STRIDE_PERIOD = 20  # issue 12: duration of the latest completed stride [s] (nan: ankle locked)
Y_HEEL_STRIKE = 21  # issue 12: time of the latest heel strike [s]
N_OUT = 22
N_MEAS = 6

# Limit bits of Y_FLAGS: the topic contract's values (one source of truth).
LIMIT_ACCELERATION = _topics.LIMIT_ACCELERATION
LIMIT_VELOCITY = _topics.LIMIT_VELOCITY
LIMIT_POSITION = _topics.LIMIT_POSITION
LIMIT_TORQUE = _topics.LIMIT_TORQUE
LIMIT_LOAD_MODEL_RANGE = _topics.LIMIT_LOAD_MODEL_RANGE
