"""ROS 2 (rclpy, Jazzy) adapters over the rollover core: thin, no physics.

Nodes (console scripts): sim_node (rollover-sim), gait_server (rollover-gait-server),
sweep_manager (rollover-sweep-manager), launcher (rollover-launch); sweep_client is the
`rollover sweep --ros` client. Helpers: convert (Params/Gait <-> messages), walker (the
simulator's episode over rollover.simulate), rawmsg (batch CDR packing), _node (main()).
Every rclpy process of the project runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless
told otherwise.
"""
