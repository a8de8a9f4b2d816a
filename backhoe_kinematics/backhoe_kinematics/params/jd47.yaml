# John Deere Model 47 backhoe: the machine of Frankel's report.  SI units throughout;
# every number converted here, once, from the inch/pound source given beside it.
#
# WRITTEN BY backhoe_kinematics/scripts/fit_jd47.py -- the linkage is an ESTIMATE.
# No pin coordinates of this machine are published.  The dimensions marked 'fitted'
# were fitted so that the cylinder strokes reproduce the dealer specification (JD
# 46/47/48 backhoe sales data, operator's manual OMLVU13145); residuals of that fit:
#   reach at ground: 114.3171 in (published 114 in, residual +3.17e-01 in)
#   digging depth: 90.6623 in (published 91 in, residual -3.38e-01 in)
#   swing arc: 180.0000 deg (published 180 deg, residual -1.14e-13 deg)
#   bucket rotation: 180.0004 deg (published 180 deg, residual +3.59e-04 deg)
#   boom smallest transmission angle: 14.6697 deg (asked at least 15 deg, residual -3.30e-01 deg)
#   stick smallest transmission angle: 15.3695 deg (asked at least 15 deg, residual +3.69e-01 deg)
#   bucket smallest transmission angle: 19.9173 deg (asked at least 15 deg, residual +4.92e+00 deg)
# Reach and depth trade against the boom's transmission limit: the weighted fit keeps
# both a fraction of an inch off rather than let the boom cylinder near its dead point.
# Replace them with measured values when somebody measures the machine.
name: jd47
gravity: 9.80665  # m/s^2, standard gravity; along -z0
dh:  # report Table 1: a(i), alpha(i), d(i); theta(i) are the joint variables
  a:
    - 0.25175101119883214  # 9.9115 in, fitted
    - 1.4048587220858146  # 55.3094 in, fitted
    - 0.9877898129887333  # 38.8894 in, fitted
    - 0.3984562329071716  # 15.6873 in, fitted
  alpha: [1.5707963267948966, 0.0, 0.0, 0.0]  # Table 1: 90, 0, 0, 0 deg
  d: [0.0, 0.0, 0.0, 0.0]  # Table 1; the boom pivot is at the swing frame's height
linkage:
  swing:  # Fig. 4 (top view), eqs. 1-2, 26-31, 44-50. Closed-form layout, see fit_jd47.swing_layout
    r_0M: 0.48363254295790403  # 19.0407 in, estimate (r_0J = 20 in)
    r_JM: 0.15544633605225647  # 6.1199 in, estimate, set by the 180 deg arc
    r_QK: 0.15008470155906048  # 5.9088 in, estimate (r_0K = 6 in)
    p_1K_z: 0.026463982276440184  # 1.0419 in, estimate (theta_10K = 10 deg)
  boom:  # Fig. 5, eqs. 3-4, 32-33, 53-57
    r_1A: 0.2947683891641996  # 11.6051 in, fitted
    theta_01A: 1.2317614094043674  # 70.5747 deg, fitted
    r_1B: 0.8458547036308846  # 33.3014 in, fitted
    theta_B12: 0.2121851675192268  # 12.1573 deg, fitted
    sense: 1  # the report's arrangement: extending the boom cylinder lowers the boom (eq. 4)
  stick:  # Fig. 6, eqs. 5-6, 34-35, 58-63
    r_2C: 0.8570748942238815  # 33.7431 in, fitted
    theta_12C: 0.196807890659584  # 11.2763 deg, fitted
    r_2D: 0.2840557797924369  # 11.1833 in, fitted
    theta_D23: 2.7700171364707242  # 158.7103 deg, fitted
    sense: 1  # the report's arrangement (eq. 6)
  bucket:  # Fig. 7, eqs. 7-12, 36-43, 64-89
    r_3F: 0.19634557261431926  # 7.7301 in, fitted
    theta_23F: 0.06966636685939234  # 3.9916 deg, fitted  # F on the line O3-D in the report: theta_23F = theta_23D
    r_EF: 0.7566169900680204  # 29.7881 in, fitted
    theta_DFE: 0.21844126401103325  # 12.5158 deg, fitted
    r_FH: 0.22683892810747425  # 8.9307 in, fitted
    r_GH: 0.23526858930523786  # 9.2625 in, fitted
    r_3G: 0.1569434243355184  # 6.1789 in, fitted
    theta_G34: 1.6580627646912078  # 95.0000 deg, fitted
cylinders:  # order: swing 1 (y_c(1)), swing 2 (y_c(2)), boom, stick, bucket
  # Strokes: stick and bucket, and the boom maximum, from a Georgia Tech simulator file
  # derived from the JD backhoe code (README "Sources": likely, not certain): stick
  # 27.25-44.625 in, bucket 23.375-37.125 in, boom max 44.625 in.  Boom minimum and the
  # swing cylinders: estimates, built with the same dead length (closed length - stroke
  # = 9.7500 in) as the stick and bucket cylinders.
  min_length: [0.4572, 0.4572, 0.6905625, 0.6921499999999999, 0.593725]  # in: 18.0000, 18.0000, 27.1875, 27.2500, 23.3750
  max_length: [0.66675, 0.66675, 1.133475, 1.133475, 0.942975]  # in: 26.2500, 26.2500, 44.6250, 44.6250, 37.1250
  # Bore and rod: not published; estimates typical of compact tractor backhoes of this
  # size (swing 2.0/1.125 in, boom 2.75/1.5 in, stick and bucket 2.5/1.25 in).
  bore: [0.0508, 0.0508, 0.06985, 0.0635, 0.0635]
  rod: [0.028575, 0.028575, 0.038099999999999995, 0.03175, 0.03175]
  relief_pressure: 17236893.23292  # Pa: 2500 psi relief valve setting, dealer spec
  # The length sensors' measuring range reaches this far past each stroke end: a reading
  # there is the rod's true length (a rod pressed into its end stop) and is taken as it
  # is; the sensor saturates at the range's ends, and a reading beyond is refused.
  # Estimate: linear position sensors are ordered with a measuring length a little over
  # the stroke (no data of this machine's sensors published).
  sensor_overrange: 0.005  # m
# Joint limits: what the strokes allow (computed from the fitted linkage), rad, in the
# report's convention (theta_3 in (pi, 2 pi), theta_4 in (pi, 3 pi)).
# deg: min -90.000, -68.062, 205.383, 218.947; max 90.000, 48.014, 323.680, 398.947
joint_limits:
  min: [-1.5707963267948957, -1.1879122298855465, 3.5846082598339577, 3.8213458066241217]
  max: [1.5707963267948957, 0.8380058648537108, 5.649277660850579, 6.962944723475163]
# Mass properties: the report's appendix (Pro/ENGINEER), lb -> kg (x 0.45359237) and
# lb in^2 -> kg m^2 (x 2.9263965e-4), inch -> m.  Assumption about the CAD frame
# (ASM_DEF_CSYS), which the report does not describe: for the swing, boom and stick
# it is the DH frame of the link (origin at the link's distal joint O1, O2, O3; x along
# the link; z along the joint axis) -- their COMs then lie inside the links (negative
# x, between the joints).  For the bucket a COM at x = +7.79 in can only lie inside the
# bucket if the CAD origin is the bucket pivot O3 with x toward the tip, so the COM is
# moved by -a4 along x4 into DH frame 4 (origin at the tip).  Inertia axes are taken
# parallel to the DH axes.  These four parts weigh 343.4 lb of the published
# 1013 lb backhoe (the frame, stabilisers and seat are not in the model).
links:
  - name: swing
    # report appendix, BASE ASSEMBLY WITH CYLINDERS: 74.7992 lb, COM (-7.9450, 3.2954, 0.0665) in
    mass: 33.928325536854985  # kg
    com: [-0.2018038509, 0.08370256817999999, 0.0016896483097999999]  # m, DH frame 1, from its origin
    inertia: [0.6797768356977326, -0.15375016406851094, 0.016715122241854473, -0.15375016406851094, 1.5443329622268296, 0.003014777513943113, 0.016715122241854473, 0.003014777513943113, 1.5676383160024858]  # kg m^2 about the COM, row-major
  - name: boom
    # report appendix, BOOM ASSEMBLY WITH CYLINDER: 108.9204 lb, COM (-26.4397, 3.1271, 0.0000) in
    mass: 49.40544876957691  # kg
    com: [-0.6715674401999999, 0.07942757546, 0.0]  # m, DH frame 2, from its origin
    inertia: [0.5907370656588199, 0.22357653719449594, 0.0, 0.22357653719449594, 4.46687654431385, 0.0, 0.0, 0.0, 4.70679716417778]  # kg m^2 about the COM, row-major
  - name: stick
    # report appendix, STICK ASSEMBLY WITH CYLINDER: 95.2743 lb, COM (-23.3632, 2.8479, 0.0000) in
    mass: 43.215694176313896  # kg
    com: [-0.593425534, 0.07233769378, 0.0]  # m, DH frame 3, from its origin
    inertia: [0.3955986529996806, -0.15951967189172897, 0.0, -0.15951967189172897, 6.447917066023411, 0.0, 0.0, 0.0, 6.593024779293508]  # kg m^2 about the COM, row-major
  - name: bucket
    # report appendix, BUCKET ASSEMBLY WITH CYLINDER: 64.4231 lb, COM (7.7946, 3.3483, -0.0007) in; CAD origin at O3, so x - a4 (15.6873 in) for frame 4 at the tip
    mass: 29.221826158154627  # kg
    com: [-0.2004727477471716, 0.08504629929999999, -1.8669901446e-05]  # m, DH frame 4, from its origin
    inertia: [0.5973794297763212, -0.13250457790468861, 0.0001744213337094101, -0.13250457790468861, 1.8159508754159084, -2.6919520217347604e-05, 0.0001744213337094101, -2.6919520217347604e-05, 1.7345441425132508]  # kg m^2 about the COM, row-major
