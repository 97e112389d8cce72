"""Where each value sits in the flat float vectors that the kernels and the compiled integrators read.

numba compiles module-level integers as constants, so a named slot costs what a bare index would.
The kernels, the integrators and the Python code that fills and reads these vectors index them by
these names (``tests/core/test_layout.py`` checks that the two sides agree). The reference triples
the kernels pass around, ``r_i = (q0_i, q0_i', q0_i'')``, are tuples, not vectors.
"""
from __future__ import annotations

# Robot parameters, ``RobotParameters.kernel_vector()``: one slot per name of PARAMETER_FIELDS.
PARAMETER_FIELDS = ("m", "m2", "Is", "m0d", "alpha", "h", "a")
P_M, P_M2, P_IS, P_M0D, P_ALPHA, P_H, P_A = range(7)
N_PARAMETERS = 7

# Closed loop ``loop``: the plant's parameters, those the controller's feedforward believes, and the
# bound on each wheel input |U_j| (inf: none).
LOOP_PLANT = 0
LOOP_MODEL = LOOP_PLANT + N_PARAMETERS
LOOP_BOUND = LOOP_MODEL + N_PARAMETERS
N_LOOP = LOOP_BOUND + 1

# Gains of a built-in controller, ``gains_vector()``: gamma (or Kp), mu (or Kd), and the reading of
# (4.10)'s garbled third component (a CYL_* value of ``_kernels``).
G_GAMMA = 0
G_MU = 3
G_VARIANT = 6
N_GAINS = 7

# Augmented state ``y``: q, q' and the running integrals of ||U||^2 (ISI), ||e||^2, ||e'||^2,
# ||P^-1 U0||^2 (feedforward) and ||P^-1 (U1 + U2)||^2 (stabilizing).
Y_Q = 0
Y_DQ = 3
Y_ISI = 6
Y_E2 = 7
Y_DE2 = 8
Y_FEEDFORWARD = 9
Y_STABILIZING = 10
N_AUG = 11
N_STATE = 6  # q and q' (Y_Q to Y_DQ + 2): what the blow-up bound and the finiteness check look at
STATE = slice(Y_Q, Y_Q + N_STATE)  # for numpy code

# Reference vector ``ref``: its kind first.
R_KIND = 0
HARMONIC = 0
SAMPLED = 1
# A harmonic reference: the number of frequency groups, offsets (3), rates (3), then the groups. A
# group is its frequency, its number of harmonics and the harmonics; a harmonic is its axis, its
# amplitude and the cosine and sine of its phase.
RH_GROUPS = 1
RH_OFFSET = 2
RH_RATE = 5
RH_FIRST_GROUP = 8
GROUP_FREQUENCY = 0
GROUP_COUNT = 1
GROUP_HEAD = 2
H_AXIS = 0
H_AMPLITUDE = 1
H_COS_PHASE = 2
H_SIN_PHASE = 3
HARMONIC_SIZE = 4
# A sampled reference: the number of intervals, the first time, the step, then per interval and axis
# the six coefficients of a quintic in the time since the interval's start.
RS_INTERVALS = 1
RS_T0 = 2
RS_STEP = 3
RS_COEFFICIENTS = 4
QUINTIC_SIZE = 6
INTERVAL_SIZE = 3 * QUINTIC_SIZE

# Settings of an adaptive run, one vector for every run of a call.
S_T0 = 0
S_T_FINAL = 1
S_RTOL = 2
S_ATOL = 3
S_MAX_STEP = 4
S_SETTLE_TOL = 5
S_SETTLE_PERIOD = 6  # 0: no settling modulo a period
S_MAX_STEPS = 7
S_BLOWUP = 8
N_SETTINGS = 9

# Statistics of an adaptive run, filled by the integrator.
ST_STATUS = 0
ST_T_END = 1
ST_NFEV = 2
ST_NSTEPS = 3
ST_NREJECTED = 4
ST_T_SETTLE = 5  # -1: never above the tolerance
ST_T_SETTLE_MODULO = 6
N_STATS = 7

# Status of a run (ST_STATUS), shared by every integrator and the result objects.
OK = 0
STEP_TOO_SMALL = 1
NONFINITE = 2
BLOWUP = 3
MAX_STEPS = 4
LAW_OUTPUT = 5  # a user's law returned something other than three finite numbers

# Work row of a run under a compiled user law: the reference handed to the law (q0, q0', q0''),
# copies of q and q' (a write into them cannot reach the integrator's state), the law's output, and
# the record of its first non-finite output (a flag, the time, the state and what it returned).
W_REF = 0  # q0 (3), then q0' at W_REF_DQ and q0'' at W_REF_DDQ
W_REF_DQ = 3
W_REF_DDQ = 6
W_Q = 9
W_DQ = 12
W_U = 15
W_FAILED = 18
W_T = 19
W_AT_Q = 20
W_AT_DQ = 23
W_AT_U = 26
N_WORK = 29  # the fixed part; a law with gains gets a fresh copy of them after it, from W_GAINS
W_GAINS = N_WORK

# A sampled-data run (``_compiled.sampled_loop``). Its settings, one float row (counts and choices
# as whole numbers): the sample period, the number of samples, the Runge-Kutta steps of a hold
# interval, the blow-up bound; how the controller sees the velocity (VELOCITY_*) and the filter's
# gain per sample; the computation delay as whole sample periods and the fraction of one that
# remains, with the steps before and after that fraction inside an interval (the interval splits
# where the delayed input takes over); and the prediction: how far ahead of its sample time the law
# is evaluated, what the state is carried along (LEAD_*), and how far the velocity estimate is
# carried along the reference's acceleration (the lead plus the estimate's own lag).
SA_PERIOD = 0
SA_SAMPLES = 1
SA_SUBSTEPS = 2
SA_BLOWUP = 3
SA_VELOCITY = 4
SA_SMOOTHING = 5
SA_DELAY_PERIODS = 6
SA_DELAY_FRACTION = 7
SA_STEPS_BEFORE = 8
SA_STEPS_AFTER = 9
SA_LEAD = 10
SA_LEAD_SOURCE = 11
SA_VELOCITY_LEAD = 12
SA_STOP = 13  # the sample at which this call stops (the run goes on at the next call)
N_SAMPLING = 14
VELOCITY_EXACT = 0
VELOCITY_DIFFERENCE = 1
VELOCITY_FILTERED = 2
VELOCITY = {"exact": VELOCITY_EXACT, "difference": VELOCITY_DIFFERENCE, "filtered": VELOCITY_FILTERED}
LEAD_NONE = -1  # no prediction: the law gets the measured pose and the velocity estimate
LEAD_MEASURED = 0  # the pose carried along the velocity estimate
LEAD_REFERENCE = 1  # the pose carried along the reference's rate, the velocity along its acceleration
LEAD_RATE = {"measured": LEAD_MEASURED, "reference": LEAD_REFERENCE}
# Its records, the rows of one array each: the true augmented state at the sample times (one row
# more than samples), and at each sample the measured pose, the velocity estimate, the pose and the
# velocity handed to the law (predicted, or the measured ones) and the inputs computed.
REC_STATE = 0
REC_MEASURED = 1
REC_ESTIMATE = 2
REC_PREDICTED = 3
REC_PREDICTED_RATE = 4
REC_INPUTS = 5
N_RECORDS = 6
# Its statistics: its status, end time, the samples done, and where the current sample stands
# (PHASE_*), so that a run paused for a Python law's inputs (AWAITING_INPUTS, not a run's final
# status) resumes where it stopped.
SD_STATUS = 0
SD_T_END = 1
SD_SAMPLES = 2
SD_PHASE = 3
N_SAMPLED_STATS = 4
PHASE_MEASURE = 0  # the sample's pose is still to be measured
PHASE_INPUTS = 1  # measured (its row of the records filled), its inputs still to be computed
PHASE_GIVEN = 2  # its inputs given by the caller in its row of the held inputs
AWAITING_INPUTS = -1
# The status of a run of a compiled batch until the integrator writes its own: one still unfinished
# when the parallel loop returns was stopped by an exception of its law.
UNFINISHED = -2
