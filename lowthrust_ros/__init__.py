"""
lowthrust_ros: the ROS 2 node around lowthrust_core (no physics here, only conversions).

Interfaces, stated once (commands in README.md, the details in docs/node.md):

- Node `lowthrust_optimiser`, executable `optimiser`.
- Typed requests (package lowthrust_interfaces, docs/ros-interfaces.md): the action
  `~/optimise_transfer` (OptimiseTransfer: feedback per continuation step, cancel) and the
  services `~/plan_transfer` (PlanTransfer) and `~/validate_transfer` (ValidateTransfer);
  the transfer travels in the request as YAML text plus `key=value` overrides. Without that
  package installed the node serves the rest and says so at start-up (`workspace`).
- The configured transfer: typed parameters named after the transfer schema of
  `lowthrust_core.spec` (`problem`, `revolutions`, `initial_orbit.perigee_altitude_km`, ...,
  `spacecraft.thrust_n`, `solver.*`), set all-or-nothing with `set_parameters_atomically`
  together with the string parameter `request_id`; `sample_step_deg` sets the sampling of
  the published profiles.
- Services (std_srvs/srv/Trigger): `~/optimise` (solves the configured transfer; answers at
  once: accepted with a JSON message, or refused with a reason starting `busy:`, `invalid:`
  or `stale:`), `~/cancel` (stops the running solve, whichever interface started it).
- Latched topics (RELIABLE, TRANSIENT_LOCAL, depth 1; subscribers must ask for
  TRANSIENT_LOCAL too): `~/control_profile` and `~/osculating_elements`
  (trajectory_msgs/JointTrajectory, `header.frame_id` = request id), `~/trajectory`
  (nav_msgs/Path in frame `earth_inertial`), `~/status` (diagnostic_msgs/DiagnosticStatus,
  value `request_id`), also on `/diagnostics`. The messages of one result share one
  `header.stamp`.
- Units: SI (m, rad, kg, s); JointTrajectory `time_from_start` is the time since departure.
"""

PACKAGE = 'lowthrust_ros'
"""The ament package name (its share directory, the `lib/<package>` of its executables)."""
