# Energy bookkeeping of the walker, all in joules (J).
#
# Potential energies are measured from the reference at the start of the
# simulation; "dissipated" is cumulative since the last reset. Their sum,
# "total", is constant within a step (between impacts and in double stance)
# up to integration error: a drift in it signals a numerical problem.

# stamp: simulated time of the sample; frame_id unused.
std_msgs/Header header

# Kinetic energy of the hip and foot masses, J.
float64 kinetic

# Energy stored in the leg springs, J.
float64 elastic

# Gravitational potential energy relative to the start, J (negative as the
# walker descends the slope).
float64 gravitational

# Energy dissipated so far (leg dampers plus impact losses at heel strike),
# J, >= 0.
float64 dissipated

# kinetic + elastic + gravitational + dissipated, J.
float64 total
