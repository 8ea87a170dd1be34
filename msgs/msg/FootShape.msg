# Shape of a semielliptical foot, in the leg's own frame.
#
# The foot is half an ellipse fixed to the lower end of the leg. Its axes are
# aligned with the leg: one across the leg (in the sagittal plane, normal to
# the leg axis) and one along the leg axis. A circular foot has ra == rb; a
# point foot has ra == rb == 0.

# Semi-axis across the leg ("foot length"), in meters. Must be >= 0.
float64 ra

# Semi-axis along the leg ("foot height"), in meters. Must be >= 0.
float64 rb
