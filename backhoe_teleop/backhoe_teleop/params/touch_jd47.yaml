# Teleoperation of the JD 47 from a Geomagic Touch (PHANToM Omni).  SI units.
# Device frame (the Touch's driver): x to the operator's right, y up, z toward the
# operator; origin at the workspace centre.  Workspace 160 x 120 x 70 mm, maximum
# force 3.3 N, continuous 0.88 N (Geomagic Touch data sheet, README "Sources").
geometry: jd47
device:
  workspace: [0.160, 0.120, 0.070]  # m, x y z extents (Touch data sheet)
  max_force: 3.3  # N: the Touch's peak force; every wrench is saturated to it
  # The device frame above in the driver's axes: each row is one device axis as the
  # driver sees it, p_device = R p_driver (a rotation; the force goes back by R^T).
  # Identity for the Touch's drivers.  A driver with z up and y away from the
  # operator, say, has x: [1, 0, 0], y: [0, 0, 1], z: [0, -1, 0].
  axes: {x: [1.0, 0.0, 0.0], y: [0.0, 1.0, 0.0], z: [0.0, 0.0, 1.0]}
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
  # m/s^2: a setpoint ramp a valve with a 50 ms spool follows without overshoot; the
  # swing's less: the whole arm's inertia on two 2 in cylinders overshoots a faster ramp
  # by decimetres at the tip (estimate, from the closed loop in lockstep, tools/lockstep.py).
  acceleration_limit: [0.5, 0.5, 1.0, 1.0, 1.0]
  # m^3/s: the machine's one pump (30 L/min, the same estimate as backhoe_dynamics'
  # jd47.yaml for the JD 4200-4410 tractors); the setpoint rates of all cylinders are
  # scaled together so that their flows do not ask for more.
  pump_flow: 5.0e-4
  rate_scaling: together  # or each: every cylinder saturating on its own (to compare)
  # m: the target's tip leads the measured tip by at most this: a machine that cannot
  # follow is not left behind by its target; the operator feels the gap (force.
  # tracking_stiffness) and slows down (estimate: past the stick's lag when it stalls
  # in the soil, about 6 cm, so that a stalled bucket is still pushed at its relief).
  leash: 0.07
  # Through a link the machine comes late, and a leashed target that aims at the stylus
  # cuts the operator's corners (a swing there and back) by tens of centimetres: it
  # aims along the stylus' path instead, over this many round trips of the link (twice
  # how late the readings' stamps say they come; none without delay).  Estimate: at 100 ms
  # round trip in lockstep, 3 keeps every waypoint of the cycle within 5 cm.
  leash_memory: 3.0
  # s: the machine's pose is predicted from a reading this old at most (its joint
  # velocities times the reading's age) for the leash and the lag force: the readings
  # of a loaded 2-core machine reach the teleop 20-40 ms late (estimate, lockstep.DEMO
  # in tools/lockstep.py); past this the prediction is not trusted further.
  prediction_horizon: 0.05
force:
  # The soil's force on the bucket (the statics of the measured cylinder forces less the
  # arm's own weight and inertia) maps onto the stylus by a compressive map: digging_scale at small
  # forces, dig_max at full_scale, distinct and monotone in between (teleop core,
  # compression_force), saturated at max_force only beyond.
  digging_scale: 2.0e-4  # N at the stylus per N at the bucket tip for small forces (3.3 N at 16.5 kN if it were linear)
  # N at the tip: the largest the JD 47 can push through the digging part of the report's
  # cycle with boom, stick and bucket at the relief pressure, 19-33 kN (from the geometry
  # file's bores, rods and relief with the statics of backhoe_kinematics.sensing; the
  # cycle's drag and curl): the digging force its relief allows (estimate: 30 kN).
  full_scale: 30000.0
  # N at the tip: a smaller estimate is not rendered.  In the air the statics of the
  # measured forces read the arm's own inertia and friction, and the valves' hunting
  # about still setpoints, as up to about 900 N (0.1-0.2 N at the stylus, enough to
  # shake a light grip at its resonance); estimate from the closed loop in lockstep.
  soil_dead_band: 900.0
  dig_max: 2.4  # N at the stylus for full_scale: leaves 0.9 N of the Touch's 3.3 N for the walls and the machine's lag (estimate)
  # 1/s: the bandwidth of the momentum observer that takes the arm's own inertia off
  # the soil's force (teleop core, _external_torque; 0: the statics alone).  Its lag,
  # 1/K (50 ms), is short against a cut's seconds.  Its corner, K / 2 pi (3.2 Hz), is
  # well below the 7 Hz at which the hand on the stylus (operator_touch.yaml: 300 N/m
  # on 0.145 kg) and a full bucket close a loop: the observer does not take the load's
  # inertia off, and at 30/s a lift and swing with 96 kg shook at 7 Hz, 5 mm RMS at the
  # tip (estimate: from the closed loop in lockstep, test_haptic_loop).
  observer_gain: 20.0
  # N/m at the stylus per m of the machine's lag behind the target, in device space: the
  # operator feels the machine fall behind (a stalled bucket, the pump shared out) as a
  # pull toward where it is.  Below the softest hand (operator_touch.yaml's
  # stiffness_range, 100 N/m): the lag is the stylus' own motion coming back a round trip
  # late, and a pull stiffer than the hand that holds the stylus makes that loop's gain
  # above 1, an oscillation at 100-200 ms of link (small-gain theorem; the value an
  # estimate, from the stability tests in lockstep).
  tracking_stiffness: 60.0
  wall_stiffness: 400.0  # N/m in device space (stiff to feel, below the Touch's ~1 N/mm)
  wall_damping: 2.0  # N s/m in device space
  # N s/m: the most damping the passivity controller adds to keep the observed energy
  # non-negative (Hannaford & Ryu 2002); a Touch renders about 2-3 N s/m stably at
  # 1 kHz, more makes it buzz (estimate).
  max_passivity_damping: 3.0
safety:
  pose_timeout: 0.05  # s: an older device pose holds the machine
  # s: an older cylinder state holds the machine (50-125 readings missed at 200-500 Hz).
  # Not 0.1 s: on a loaded machine the simulator's readings can pause for over 0.1 s,
  # and a hold stops the machine mid-cycle.  Between holds the setpoints do not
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
# Levers mode (mode: levers): a gamepad's sticks as the machine's valve levers, each
# stick axis one function's rate, with no coordinated motion; the setpoints then pass
# the same limits as in the other modes (setpoints above).
levers:
  pattern: iso  # or sae, or a pattern file's path (levers_iso.yaml says what one holds)
  # At full stick: the swing in rad/s (its two cylinders as one joint), the boom, stick
  # and bucket cylinders in m/s.  The cylinders' are their setpoint speed limits above;
  # the swing's is about the swing cylinders' 0.2 m/s at mid-swing, where 1 rad of
  # swing takes 0.19 m of each (from the geometry file's linkage; estimate).
  rate: [1.0, 0.12, 0.15, 0.15]
  # Share of a stick's travel about its centre that asks nothing: a gamepad's sticks
  # rest within a few per cent of it (estimate).
  dead_band: 0.1
  # s: a function's target leads the machine by at most this much of its full rate, so
  # a function that cannot follow does not wind up, and a released lever stops the
  # machine within about as far (estimate: a few cm of cylinder, past the machine's lag).
  lead: 0.25
  # s: an older Joy holds the machine.  joy_node and joy_linux_node send a stick held
  # still again only at their autorepeat_rate (Hz): run them with 20 or more, or a
  # still stick reads as a lost pad (estimate: 10 Joys missed at 20 Hz).
  joy_timeout: 0.5
# A design grade (grade control): the tip's target never goes below the plane z = height
# + reach tan(slope) in the base frame (m, rad; the same at every swing angle), and the
# stylus meets it as a floor of force.wall_stiffness.  Off unless enabled; height and
# slope are a user's choice, not the machine's: here an example, the grade that
# docs/benchmarks.md's study measures, a level cut 0.2444 m below the ground of
# backhoe_dynamics' jd47.yaml (-0.3556 m).
grade:
  enabled: false
  height: -0.6  # m (example)
  slope: 0.0  # rad (example)
