# Hydraulics and soil of the simulated Bobcat 435 (backhoe_dynamics).  SI units; the
# GT excavator simulator's startup file (README "Sources") where it gives a
# value, otherwise as the JD 47's file.
geometry: bobcat435
hydraulics:
  bulk_modulus: 1.0342e+9  # Pa: 150000 psi, GT file
  tank_pressure: 3.0e+5  # Pa: estimate (see jd47.yaml)
  pump_flow: 7.5e-4  # m^3/s: 18 cc/rev at 2500 rpm, GT file
  valve_pressure_drop: 2.0e+6  # Pa: as jd47.yaml
  # 1/m: boom, stick, bucket as jd47.yaml.  The Bobcat swings with a motor; this file
  # borrows the JD 47's swing cylinders (geometry), which here carry 43 times the JD 47's
  # inertia about z0 (M[0,0] 8200 vs 190 kg m^2).  So low a swing gain because that
  # inertia on the oil's spring hunts at higher ones, and on the GT file's 1.5 L of line
  # per chamber (its swing motor's) at any; with the JD 47's lines (below) 2/m settles
  # (test_swing_step_settles_without_hunting).  A slow swing: the stand-in of a stand-in.
  position_gain: [2.0, 2.0, 15.0, 15.0, 15.0]
  line_volume_head: [6.75e-4, 6.75e-4, 2.0e-3, 1.5e-3, 3.0e-3]  # m^3: GT file; swing as jd47.yaml
  line_volume_rod: [6.75e-4, 6.75e-4, 3.0e-3, 2.0e-3, 3.5e-3]  # m^3: GT file; swing as jd47.yaml
  leakage: 6.0e-13  # m^3/(s Pa): GT file
  coulomb_friction: [1450.0, 1450.0, 15300.0, 1450.0, 100.0]  # N: GT file (swing as stick)
  viscous_friction: [19300.0, 19300.0, 1260.0, 19300.0, 28800.0]  # N s/m: GT file (swing as stick)
  relief_conductance: 1.0e-9  # m^3/(s Pa): as jd47.yaml
  end_stop_modulus: 2.0e+11  # Pa: steel, as jd47.yaml (stiffness = E x rod section / max length)
  end_stop_damping: 2.0e+5  # N s/m: as jd47.yaml
  spool_time_constant: 0.05  # s: proportional valve spool lag (typical 30-80 ms; estimate)
  # Dynamic pressure feedback in the servo law (hydraulics.py): off, not tuned for this
  # machine (jd47.yaml says how it was for that one).
  pressure_feedback_gain: [0.0, 0.0, 0.0, 0.0, 0.0]  # 1/Pa
  pressure_feedback_time_constant: [0.2, 0.2, 0.05, 0.05, 0.05]  # s (unused while the gain is 0)
  friction_speed: 0.002  # m/s: as jd47.yaml
soil:
  material: loam  # one of soils.yaml (loose_sand, loam, clay); the node's soil parameter picks another
  ground_height: -0.6756  # m: the JD 47's 14 in scaled by 1.9, the machines' size ratio (estimate)
  # The bearing: what holds a bucket pressed into the ground (the cutting wedge resists
  # motion, not a still push), at most this per metre below the terrain, taken up over
  # failure_travel of pushing in and given back over as much moving on or up (soil.py),
  # and its damping while pushing in (estimates: the JD 47 pushes about 7 kN down at
  # full reach).
  bearing_stiffness: 4.0e+4  # N/m (estimate)
  bearing_damping: 8.0e+3  # N s/m (estimate)
  # m: the blade's travel over which the soil's resistance builds up to the wedge's
  # failure force (elastic before it): passive resistance is mobilised over displacements
  # of 1-5 % of the wall's height (the JD 47's 2 cm scaled by 1.9, rounded; estimate).
  failure_travel: 0.04
  release_time: 0.01  # s: out of the soil, its deflection relaxes over this (numerical choice)
  # rad: the rake angles the wedge is taken over (10-100 deg); a bucket tilted past them
  # cuts as at the nearest (the wedge has no solution for a blade leaning far forward).
  rake_range: [0.1745, 1.7453]
  terrain:  # a height field over the reachable area, cut by the bucket's edge
    x_range: [-2.0, 6.4]  # m, base frame
    y_range: [-6.4, 6.4]  # m
    resolution: 0.05  # m: a cell is 5 cm square (a parameter: finer costs memory, not the step)
bucket:
  width: 0.61  # m: 24 in (estimate: a general-purpose bucket of a 3.5 t excavator)
  capacity: 0.14  # m^3 heaped (estimate, the size of a 24 in bucket on a 3.5 t machine)
  load_com: [-0.38, 0.19, 0.0]  # m, DH frame 4: the JD 47's estimate scaled by 1.9 (estimate)
  dump_angle: 1.3963  # rad: 80 deg of phi (eq. 16); the cycle's dump waypoint is at 100 deg, its curl at -20 deg
  dump_rate: 0.28  # m^3/s: a full bucket pours out in half a second (estimate)
# Rest pose (rad): tip 3.42 m out at boom-pivot height, bucket angle 30 deg.
rest_pose: [0.0, 0.521291, 5.108976, 4.31811]
