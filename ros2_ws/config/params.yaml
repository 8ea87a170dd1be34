# Parameters of the rollover nodes, ROS 2 params-file format: one section per kind of node.
# Read by `rollover-launch` (its default file) and by ros2_ws/launch/rollover.launch.py.
# Units SI unless the name says otherwise (slope_deg). See the docstrings of
# src/rollover_ros/{sim_node,gait_server,sweep_manager}.py for every parameter.

rollover_launch:
  ros__parameters:
    gait_servers: 2          # gait servers to start: /rollover/gait_0 ... gait_<N-1>
    sim: true                # start the simulator
    sweep: true              # start the sweep manager

rollover_sim:
  ros__parameters:
    ra: 0.363                # foot semi-axis across the leg, m
    rb: 0.363                # foot semi-axis along the leg, m
    hip_mass: 80.0           # M, kg
    foot_mass: 1.296         # m, kg (each leg)
    foot_mass_offset: 0.1485 # l, m above the foot bottom
    stiffness: 23309.0       # k, N/m
    damping: 909.56          # b, N s/m
    natural_leg_length: 1.0  # Lnat, m
    gravity: 9.81            # m/s^2
    slope_deg: -2.0          # degrees, negative = downhill
    # initial_state: [theta, psi, L1, L2, dtheta, dpsi, dL1, dL2]   # default: the gait's fixed point
    perturb: 0.0             # added to theta, psi and their rates of the initial state
    rate_hz: 1000.0          # samples per simulated second
    real_time_factor: 1.0    # 1 = wall clock, 0 = as fast as possible
    steps: 0                 # 0 = walk forever
    marker_rate_hz: 30.0     # walker/markers per simulated second, 0 = none
    clock_rate_hz: 100.0     # /clock per simulated second
    wait_for_subscribers: 0  # hold at t = 0 until this many subscribers are matched
    ack_timeout_s: 1.0       # longest wait for subscribers to acknowledge a batch

rollover_gait_server:
  ros__parameters:
    max_iterations_cap: 200  # requests asking for more Newton iterations get this many
    min_tolerance: 1.0e-12   # requests asking for a tighter tolerance get this one
    time_limit_s: 30.0       # a search running longer is stopped (STATUS_NO_CONVERGENCE, with that reason)

rollover_sweep:
  ros__parameters:
    # servers: ["/rollover/gait_0/find_gait"]   # default: every /rollover/gait_*/find_gait
    request_timeout_s: 60.0     # a server that has not answered by then is marked bad
    bad_server_cooldown_s: 300.0
    default_bag_path: out/sweep      # used when the goal's bag_path is empty (relative: to the cwd)
    tolerance: 0.0              # per request; 0 = the server's default (1e-9)
    max_iterations: 0           # per request; 0 = the server's default (40)
    warm_start: auto            # send a solved neighbour's gait (fixed point, foot, slope) for the
                                # server to continue from: auto = always; never = no guess
