# Result of a search for a periodic gait (a fixed point of the step-to-step
# Poincare map P) for one foot shape and set of walker parameters.
#
# State convention (fixed_point and similar 8-vectors), at the start of a step,
# just after toe-off of the trailing foot and the leg swap:
#   [0] theta   stance leg angle from the slope normal, rad
#   [1] psi     swing leg angle relative to the stance leg, rad
#   [2] L1      stance leg length, m
#   [3] L2      swing leg length, m
#   [4] dtheta  rate of theta, rad/s
#   [5] dpsi    rate of psi, rad/s
#   [6] dL1     rate of L1, m/s
#   [7] dL2     rate of L2, m/s

# Status codes (field "status").
uint8 STATUS_OK=0                     # a fixed point was found (see "stable")
uint8 STATUS_NO_CONVERGENCE=1         # the fixed point solver did not converge
uint8 STATUS_NO_HEEL_STRIKE=2         # the swing foot never struck the ground
uint8 STATUS_FALL=3                   # the walker fell (hip below 0.4 m above the ground)
uint8 STATUS_LEADING_FOOT_LIFT=4      # the leading foot lifted off during double stance
uint8 STATUS_FLIGHT=5                 # the stance foot's normal force went negative in single stance
uint8 STATUS_DOUBLE_STANCE_TIMEOUT=6  # double stance did not end within the time limit
uint8 STATUS_INVALID_REQUEST=7        # the request was malformed (e.g. negative ra, uphill slope)
uint8 STATUS_INTERNAL_ERROR=8         # an unexpected error in the solver; see "message"
uint8 STATUS_NEGATIVE_IMPULSE=9       # the impact required a pulling (negative) ground impulse
uint8 STATUS_CANCELLED=10             # the computation was cancelled
uint8 STATUS_SWING_FELL_BACK=11       # the swing leg fell back behind the hip with its foot off the ground

# stamp: when the result was computed (wall clock); frame_id unused (empty).
std_msgs/Header header

# Inputs, echoed back, with defaults filled in (use_defaults false, no zeros).
FootShape foot
BipedParams params

# True if a fixed point was found (status == STATUS_OK).
bool found

# True if found and every eigenvalue of the Poincare map's Jacobian lies
# strictly inside the unit circle (max_abs_eigenvalue < 1).
bool stable

# The fixed point, in the state convention above (rad, rad, m, m, rad/s,
# rad/s, m/s, m/s). NaN if not found.
float64[8] fixed_point

# Eigenvalues of the Jacobian of P at the fixed point: real and imaginary parts,
# same length and order (dimensionless). Empty if not found.
float64[] eigenvalues_real
float64[] eigenvalues_imag

# Largest eigenvalue modulus (dimensionless). The gait is stable if < 1.
float64 max_abs_eigenvalue

# Average walking speed along the slope, in m/s (step_length / step_period).
float64 velocity

# Distance along the slope between consecutive foot contacts, in meters.
float64 step_length

# Duration of one step, in seconds.
float64 step_period

# Specific cost of transport: energy dissipated per step divided by
# (total weight * step_length), dimensionless.
float64 cot

# Peak normal ground reaction force on the leading foot during double stance,
# in N.
float64 peak_grf

# peak_grf divided by the total weight (M + 2m) * g, in body weights.
float64 peak_grf_normalized

# Required coefficient of friction: max over the step of |Fx / N| (tangential
# over normal ground force), dimensionless.
float64 required_friction

# Number of solver iterations used.
uint32 iterations

# Max-norm of P(x) - x at the returned point (mixed units: rad, m, rad/s, m/s).
float64 residual

# One of the STATUS_* constants above.
uint8 status

# Human readable detail (empty when status == STATUS_OK and nothing to add).
string message
