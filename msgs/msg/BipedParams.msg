# Physical parameters of the passive biped walker (compass gait with
# telescoping spring-damper legs and semielliptical feet).
#
# Defaults are those of Table I. A field left at 0 means "the Table I default
# for that field", so a zero-initialised message describes the default walker.
# Units are SI throughout.

# If true, every other field is ignored and Table I is used as a whole.
bool use_defaults

# Hip (point) mass M, in kg. 0 -> default 80.
float64 hip_mass

# Mass m of each foot/leg, in kg. 0 -> default 1.296.
float64 foot_mass

# Offset l of the foot mass from the foot's centre along the leg, in meters.
# 0 -> default 0.1485.
float64 foot_mass_offset

# Leg spring stiffness k, in N/m. 0 -> default 23309.
float64 stiffness

# Leg damping coefficient b, in N*s/m. 0 -> default 909.56.
float64 damping

# Natural (unloaded) leg length Lnat, hip to foot, in meters. 0 -> default 1.0.
float64 natural_leg_length

# Ground slope angle, in radians. Negative = downhill in the direction of
# walking. 0 -> default -2 deg (-0.034906585 rad). A positive (uphill) slope
# is rejected as an invalid request.
float64 slope

# Gravitational acceleration, in m/s^2 (magnitude, > 0). 0 -> default 9.81.
float64 gravity
