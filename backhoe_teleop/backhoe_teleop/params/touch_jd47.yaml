# Teleoperation of the JD 47 from a Geomagic Touch (PHANToM Omni).  SI units.
# Device frame (the Touch's driver): x to the operator's right, y up, z toward the
# operator; origin at the workspace centre.  Workspace 160 x 120 x 70 mm, maximum
# force 3.3 N, continuous 0.88 N (Geomagic Touch data sheet, README "Sources").
geometry: jd47
device:
  workspace: [0.160, 0.120, 0.070]  # m, x y z extents (Touch data sheet)
  max_force: 3.3  # N: the Touch's peak force; every wrench is saturated to it
# Position mode: machine target = centre + scale * device coordinate, per machine axis:
# swing (rad) from device x, tip height z0 (m) from device y, reach (m, from the swing
# axis) from -device z (pushing the stylus away reaches out), bucket angle from the
# stylus pitch.  Defaults: the device box maps onto swing +-85 deg, height -1.2..0.1 m,
# reach 1.3..2.6 m, and +-1 rad of stylus pitch onto bucket angle 65 +-86 deg: every
# point of it is reachable inside the strokes (less the margins below) with some stylus
# pitch, and the report's digging cycle (backhoe_kinematics.trajectory) lies inside it,
# so haptic_player never leaves the Touch's workspace (test_teleop_core).
mapping:
  centre: {swing: 0.0, height: -0.55, reach: 1.95, bucket_angle: 1.134}  # rad, m, m, rad
  scale: {swing: 18.54, height: 10.8334, reach: 18.5715, bucket_angle: 1.5}  # rad/m, m/m, m/m, rad/rad
  mode: position  # or rate
  rate_dead_band: 0.01  # m from the centre (rate mode)
  rate_gain: 20.0  # (machine unit/s) per m beyond the dead band (rate mode)
setpoints:
  # m kept inside each stroke end.  The swing cylinders' maximum is only 6 mm past their
  # dead point (the length they pass through mid-swing), so their margin is smaller.
  stroke_margin: [0.003, 0.003, 0.01, 0.01, 0.01]
  speed_limit: [0.20, 0.20, 0.12, 0.15, 0.15]  # m/s per cylinder: below the pump-limited speeds of the simulated machine
  acceleration_limit: [1.0, 1.0, 1.0, 1.0, 1.0]  # m/s^2: a setpoint ramp a valve with a 50 ms spool follows without overshoot
force:
  digging_scale: 2.0e-4  # N at the stylus per N at the bucket tip (3.3 N at 16.5 kN)
  wall_stiffness: 400.0  # N/m in device space (stiff to feel, below the Touch's ~1 N/mm)
  wall_damping: 2.0  # N s/m in device space
safety:
  pose_timeout: 0.05  # s: an older device pose holds the machine
  # s: an older cylinder state holds the machine (50-125 readings missed at 200-500 Hz).
  # Not 0.1 s: on a loaded machine the simulator's readings can pause for over 0.1 s,
  # and a hold re-anchors the mapping mid-cycle.  Between holds the setpoints do not
  # depend on the state (only the force fed back and the anchor do).
  state_timeout: 0.25
  # s: no cylinder state this long and the machine is gone (simulator or driver down):
  # no more commands (the machine's own command timeout closes its valves), and the
  # loop resumes only on the deadman's next press, never by itself (estimate: 4x the
  # state timeout, past any pause of a loaded machine).
  state_lost_timeout: 1.0
  # m: the stylus moving farther than this between two poses is a glitch, not a hand (a
  # hand at 2 m/s moves 2 mm per 1 kHz sample, 8 mm per 250 Hz one): hold, and re-anchor
  # at the next pose, so the machine does not follow the jump (estimate).
  max_pose_step: 0.02
