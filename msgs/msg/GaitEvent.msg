# A discrete event of a walking simulation (heel strike, toe-off, fall, reset).

# Event kinds (field "event").
uint8 HEEL_STRIKE=0   # the swing foot touched the ground; double stance begins
uint8 TOE_OFF=1       # the trailing foot left the ground; the legs swap roles
uint8 FALL=2          # the walker fell; the simulation stops or resets
uint8 RESET=3         # the simulation was (re)started from a new initial state

# Feet (field "foot"): the foot the event concerns (for HEEL_STRIKE the
# striking foot, for TOE_OFF the foot lifting off; for FALL and RESET the
# stance foot).
uint8 FOOT_LEFT=0
uint8 FOOT_RIGHT=1

# stamp: the simulated time of the event as a ROS time; frame_id unused.
std_msgs/Header header

# One of HEEL_STRIKE, TOE_OFF, FALL, RESET.
uint8 event

# One of FOOT_LEFT, FOOT_RIGHT.
uint8 foot

# Number of the step the event belongs to, counting from 0 at the last RESET.
uint32 step_index

# Simulated time of the event since the last RESET, in seconds.
float64 time

# Walker state at the event, in the GaitResult state convention:
# [theta, psi (rad), L1, L2 (m), dtheta, dpsi (rad/s), dL1, dL2 (m/s)].
float64[8] state

# Energy dissipated since the last RESET (dampers and heel-strike impacts), in J, at the event
# (a heel strike's own impact loss included). NaN if unknown.
float64 dissipated

# Kinetic energy lost in this heel strike's impact, in J (0 for other events). It is included
# in `dissipated` from this event on.
float64 impact_loss

# Hip position along the slope (x of the slope frame), in m, measured from the stance foot's
# contact reference at the last RESET. Differences between toe-offs are step lengths, and
# dissipated / (Mtot g hip advance) is the cost of transport (paper eq. 30). NaN if unknown.
float64 hip_x

# Human readable detail (e.g. why the walker fell); may be empty.
string message
