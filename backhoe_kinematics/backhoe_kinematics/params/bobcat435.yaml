# Bobcat 435 compact excavator.  SI units; every number converted here, once, from
# the inch values of the Georgia Tech excavator-simulator parameter file (quoted in
# README "Sources"), given beside it.  Written by
# backhoe_kinematics/scripts/make_bobcat435.py, which explains the angle conversions.
# This machine swings with a hydraulic motor: the swing entries (linkage.swing and the
# first two cylinders) BORROW the JD 47's swing-cylinder layout so that the same code
# runs; they are not the Bobcat's.
name: bobcat435
gravity: 9.80665  # m/s^2, standard gravity; along -z0
dh:
  a: [0.8011744199999999, 2.6416, 1.3716, 0.87917782]  # in: 31.5423, 104.0, 54.0, 34.6133
  alpha: [1.5707963267948966, 0.0, 0.0, 0.0]
  d: [-0.042671999999999995, 0.0, 0.0, 0.0]  # d1 = -1.68 in (DH joint offset of that file)
linkage:
  swing:  # BORROWED from jd47.yaml (this machine has a swing motor)
    r_0M: 0.48363254295790403
    r_JM: 0.15544633605225647
    r_QK: 0.15008470155906048
    p_1K_z: 0.026463982276440184
  boom:
    r_1A: 0.37715444  # r1A = 14.8486 in
    theta_01A: 4.242940323593796  # 2 pi - t01A; t01A = t01o + acos((ro1^2 + r1A^2 - roA^2)/(2 ro1 r1A)) = 116.8974 deg (t01o 0.57 rad, ro1 6.76942, roA 15.6884 in)
    r_1B: 1.38417046  # r1B = 54.4949 in
    theta_B12: 0.30376283692018163  # tB12 = 17.4043 deg by the cosine law (r1B, a2, r2B = 54.4949 in)
    sense: -1  # boom cylinder below the boom: extending it raises the boom
  stick:
    r_2C: 1.35005826  # r2C = 53.1519 in
    theta_12C: 0.651968007621556  # t12C = 37.3550 deg by the cosine law (a2, r2C, r1C = 69.6644 in)
    r_2D: 0.37594794  # r2D = 14.8011 in
    theta_D23: 2.487942234906053  # tD23 = 142.5486 deg by the cosine law (r2D, a3, r3D = 66.3633 in)
    sense: 1
  bucket:
    r_3F: 0.19651739786402364  # |(r3I, rFI)| = |(7.7154, 0.576462)| in
    theta_23F: 0.07457719489354747  # atan2(rFI, r3I) = 4.2730 deg
    r_EF: 1.0370718399999999  # rEF = 40.8296 in
    theta_DFE: 0.21667986002076223  # alfa - theta_23F, alfa = 16.6878 deg
    r_FH: 0.27909774  # rFH = 10.9881 in
    r_GH: 0.31481267999999996  # rGH = 12.3942 in
    r_3G: 0.219860368  # r3G = 8.65592 in
    theta_G34: 1.5976779929965623  # tG34 = 91.5402 deg by the cosine law (r3G, a4, r4G = 35.9042 in)
cylinders:  # swing 1, swing 2 (BORROWED from jd47), boom, stick, bucket
  min_length: [0.4572, 0.4572, 1.03074978, 1.0116566, 0.76729336]  # boom/stick/bucket in: 40.5807, 39.829, 30.2084
  max_length: [0.66675, 0.66675, 1.7114011999999998, 1.6722725, 1.2679019599999999]  # in: 67.378, 65.8375, 49.9174
  bore: [0.0508, 0.0508, 0.09525, 0.08255, 0.07619999999999999]  # in: 3.75, 3.25, 3.0
  rod: [0.028575, 0.028575, 0.0508, 0.0508, 0.044449999999999996]  # in: 2.0, 2.0, 1.75
  relief_pressure: 19300000.0  # Pa: 193 bar, that simulator's startup file
  # The length sensors' measuring range reaches this far past each stroke end: a reading
  # there is the rod's true length (a rod pressed into its end stop) and is taken as it
  # is; the sensor saturates at the range's ends, and a reading beyond is refused.
  # Estimate: linear position sensors are ordered with a measuring length a little over
  # the stroke (no data of this machine's sensors published).
  sensor_overrange: 0.005  # m
# Joint limits of that file (deg): theta_2 (-63.0, 66.0), theta_3 (-145.0, -22.0),
# theta_4 (-154.0, 33.0), measured from the previous link's x axis; the report's
# convention adds 2 pi to theta_3 and theta_4.  Swing: the JD 47's arc (borrowed).
joint_limits:
  min: [-1.5707963267948957, -1.0995574287564276, 3.752457891787808, 3.5953782591083185]
  max: [1.5707963267948957, 1.1519173063162575, 5.899212871740834, 6.859143960337715]
links:
  - name: swing
    # ESTIMATE: JD 47 swing scaled by s = 3.1824 (a_i ratio)
    mass: 1093.5281805709515  # kg
    com: [-0.6422221798778777, 0.266375718591088, 0.005377150217437835]  # m, DH frame 1, from its origin
    inertia: [221.89402921855685, -50.18741682063744, 5.456181541283104, -50.18741682063744, 504.10406099203243, 0.9840893284922104, 5.456181541283104, 0.9840893284922104, 511.7114382665704]  # kg m^2 about the COM, row-major
  - name: boom
    # ESTIMATE: JD 47 boom scaled by s = 1.8803 (a_i ratio)
    mass: 328.45665056909775  # kg
    com: [-1.2627693604652408, 0.14935016598937378, 0.0]  # m, DH frame 2, from its origin
    inertia: [13.885650832332253, 5.255308851023955, 0.0, 5.255308851023955, 104.99677709625867, 0.0, 0.0, 0.0, 110.63626401619966]  # kg m^2 about the COM, row-major
  - name: stick
    # ESTIMATE: JD 47 stick scaled by s = 1.3886 (a_i ratio)
    mass: 115.69918342515453  # kg
    com: [-0.8240037017305055, 0.10044483095897212, 0.0]  # m, DH frame 3, from its origin
    inertia: [2.042064574939449, -0.8234342268509364, 0.0, -0.8234342268509364, 33.28389245724895, 0.0, 0.0, 0.0, 34.032932724632204]  # kg m^2 about the COM, row-major
  - name: bucket
    # ESTIMATE: JD 47 bucket scaled by s = 2.2065 (a_i ratio)
    mass: 313.9031313052991  # kg
    com: [-0.44233513941499697, 0.18765127470113108, -4.1194394508902406e-05]  # m, DH frame 4, from its origin
    inertia: [31.24141932013882, -6.92965119623954, 0.00912179052906776, -6.92965119623954, 94.96959542929734, -0.0014078221932114587, 0.00912179052906776, -0.0014078221932114587, 90.71223109546558]  # kg m^2 about the COM, row-major
