# Hydraulics and soil of the simulated JD 47 (backhoe_dynamics).  SI units; sources
# beside each value.  Where the JD 47 has no published figure, the Georgia Tech
# excavator simulator's startup file (Bobcat 435, partly Purdue excavator data, quoted
# in the Georgia Tech excavator-simulator parameter file, see README "Sources") is used and scaled as stated: ESTIMATES.
geometry: jd47
hydraulics:
  bulk_modulus: 1.0342e+9  # Pa: 150000 psi, GT simulator startup file
  tank_pressure: 3.0e+5  # Pa: 3 bar return-line pressure (estimate; that file's 30 bar would hold loads up by itself)
  pump_flow: 5.0e-4  # m^3/s = 30 L/min: estimate for the JD 4200-4410 tractors' hydraulic pump
  valve_pressure_drop: 2.0e+6  # Pa: load-sensing margin; a fully open valve passes pump_flow at this drop (typical 20 bar)
  # 1/m per cylinder: full spool at 67 mm of error (boom, stick, bucket); with the spool
  # lag that loop is at least critically damped (1 >= 4 lag gain v_max).  The swing
  # carries the whole arm's inertia about z0 on the oil's spring, and its two cylinders
  # act on one joint: at 15/m it hunted +-5 mm around a held setpoint (simulated), at
  # 7.5/m still 3 mm after a 0.3 rad swing; at 5/m it is within 0.3 mm, still, 8 s after
  # (test_dynamics: test_swing_step_settles_without_hunting).
  position_gain: [5.0, 5.0, 15.0, 15.0, 15.0]
  # Oil volumes between valve and piston, m^3: the GT file's Bobcat figures (swing 15/15,
  # boom 20/30, stick 15/20, bucket 30/35 e-4 m^3) scaled by 0.45, the ratio of the two
  # machines' boom-cylinder piston areas (2.75 in vs 3.75 in bore).
  line_volume_head: [6.75e-4, 6.75e-4, 9.0e-4, 6.75e-4, 1.35e-3]
  line_volume_rod: [6.75e-4, 6.75e-4, 1.35e-3, 9.0e-4, 1.575e-3]
  leakage: 6.0e-13  # m^3/(s Pa): internal leakage, GT simulator startup file
  # Friction: the GT file's Bobcat values (Coulomb boom 1.53e+4, stick 1.45e+3, bucket 1e+2 N)
  # are for a 3.5 t machine; taken here at 10 % for the smaller seals (estimate), swing as stick.
  coulomb_friction: [145.0, 145.0, 1530.0, 145.0, 10.0]
  viscous_friction: [1930.0, 1930.0, 126.0, 1930.0, 2880.0]  # N s/m: GT file values / 10 (estimate)
  relief_conductance: 1.0e-9  # m^3/(s Pa): 1 L/s per MPa over the relief setting (stiff relief; numerical choice)
  # End stops: the piston bottoms on steel.  What gives is the load path, the rod in
  # compression first: stiffness = E x rod section / max length, per cylinder (jd47:
  # 1.4e8-2.0e8 N/m, under 1 mm at 100 kN).  E: Young's modulus of steel, 200 GPa
  # (handbook value); the pins and the barrel in series would make the stop a little
  # softer (estimate, an upper bound).
  end_stop_modulus: 2.0e+11  # Pa
  end_stop_damping: 2.0e+5  # N s/m: dissipates only while moving into the stop
  spool_time_constant: 0.05  # s: proportional valve spool lag (typical 30-80 ms; estimate)
  # Dynamic pressure feedback in the servo law (hydraulics.py): spool per Pa of the load
  # pressure's swing about its low-pass.  Without it the loaded arm rings on its oil
  # columns at 6-7 Hz (damping ratio about 0.06, simulated) and a held swing with the arm
  # out can hunt; the feedback bleeds the chambers like a leak in that band only, so a
  # steady load is still held without error.  Boom, stick, bucket: full spool at 200 bar
  # of swing, the low-pass's corner at 3.2 Hz; the swing, whose hunting is slower
  # (0.7 Hz), at 2000 bar over a 0.8 Hz corner.  A numerical choice, tuned in simulation
  # (test_dynamics: test_the_loaded_arm_does_not_ring_on_its_oil): an estimate.
  pressure_feedback_gain: [5.0e-9, 5.0e-9, 5.0e-8, 5.0e-8, 5.0e-8]  # 1/Pa
  pressure_feedback_time_constant: [0.2, 0.2, 0.05, 0.05, 0.05]  # s
  friction_speed: 0.002  # m/s: Coulomb friction smoothed over 2 mm/s (numerical choice)
soil:
  material: loam  # one of soils.yaml (loose_sand, loam, clay); the node's soil parameter picks another
  ground_height: -0.3556  # m: 14 in below the boom pivot (dealer spec: boom pivot 14 in above ground)
  # The bearing: what holds a bucket pressed into the ground (the cutting wedge resists
  # motion, not a still push), at most this per metre below the terrain, taken up over
  # failure_travel of pushing in and given back over as much moving on or up (soil.py),
  # and its damping while pushing in (estimates: the JD 47 pushes about 7 kN down at
  # full reach).
  bearing_stiffness: 1.0e+4  # N/m (estimate)
  bearing_damping: 2.0e+3  # N s/m (estimate)
  # m: the blade's travel over which the soil's resistance builds up to the wedge's
  # failure force (elastic before it): passive resistance is mobilised over displacements
  # of 1-5 % of the wall's height (2 % of a 1 m cut, 2 cm; estimate: 1 cm let the
  # closed loop at 20 ms of force delay chatter in the soil, test_haptic_loop).
  failure_travel: 0.02
  release_time: 0.01  # s: out of the soil, its deflection relaxes over this (numerical choice)
  # rad: the rake angles the wedge is taken over (10-100 deg); a bucket tilted past them
  # cuts as at the nearest (the wedge has no solution for a blade leaning far forward).
  rake_range: [0.1745, 1.7453]
  terrain:  # a height field over the reachable area, cut by the bucket's edge
    x_range: [-1.0, 3.4]  # m, base frame
    y_range: [-3.4, 3.4]  # m
    resolution: 0.05  # m: a cell is 5 cm square (a parameter: finer costs memory, not the step)
bucket:
  width: 0.4064  # m: 16 in, of the 9-36 in buckets the dealer sheet lists (estimate: a mid-size one)
  capacity: 0.06  # m^3 heaped, about 2 ft^3: a 16 in bucket 0.40 m from pivot to teeth (estimate, no published figure)
  load_com: [-0.20, 0.10, 0.0]  # m, DH frame 4 (at the teeth): near the empty bucket's own COM (-0.200, 0.085, 0), a little deeper in the bucket (estimate)
  dump_angle: 1.3963  # rad: 80 deg of phi (eq. 16); the cycle's dump waypoint is at 100 deg, its curl at -20 deg
  dump_rate: 0.12  # m^3/s: a full bucket pours out in half a second (estimate)
# Rest pose (rad, report convention): the digging cycle's 'ready' waypoint, tip 1.8 m out
# at boom-pivot height, bucket angle 30 deg (reverse kinematics, eqs. 17-25).
rest_pose: [0.0, 0.63223, 4.958062, 4.358085]
