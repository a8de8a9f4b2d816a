# haptic_player's operator: a hand holding a Geomagic Touch's stylus (backhoe_teleop.operator).
# SI units.  The stylus is a mass pushed by the device's motor and by the hand, a
# spring-damper toward the operator's intended point on the digging cycle.
device:
  mass: 0.045  # kg: the Touch's apparent mass at the tip, about 45 g as its makers state it (estimate: check your unit's sheet)
  max_force: 3.3  # N: the Touch's peak force (Geomagic Touch data sheet, README "Sources")
  force_delay: 0.002  # s: the teleop's wrench to the motor: the driver's 1 kHz servo tick and the DDS hop (estimate)
hand:
  mass: 0.10  # kg: the fingers and hand that move with the stylus (estimate)
  # N/m: hand stiffness in a maintained posture is a few hundred to about a thousand N/m
  # (Mussa-Ivaldi, Hogan & Bizzi 1985, J. Neurosci. 5:2732-2743; Tsuji, Morasso, Goto &
  # Ito 1995, Biol. Cybern. 72:475-485); a relaxed grip on a stylus sits low in it
  # (estimate within that range).
  stiffness: 300.0
  stiffness_range: [100.0, 1000.0]  # N/m: the range above, swept by the stability tests
  damping: 5.0  # N s/m: hand viscosity of the same studies, of order 5-20 N s/m (estimate at the low end, as the stiffness)
intent:
  # N: the operator slows down against resistance: the intended point advances along the
  # cycle at 1 / (1 + |felt force| / slow_force) of its nominal rate (estimate: half speed
  # near the Touch's peak force, two thirds at the 1.5 N a dig gives).
  slow_force: 3.0
  # 1/s: in rate mode the operator watches the bucket and asks, beyond the cycle's own
  # rate, this much rate per unit of the bucket's lag behind where it should be (a
  # correction over about half a second: visual tracking by hand follows below about
  # 1 Hz; estimate).
  rate_correction: 1.25
  # m: in every stylus mode the operator waits for the bucket: the intent keeps the cycle's
  # pace while the bucket seen is within wait_lag of where it should be, and advances at
  # 1 / (1 + (lag - wait_lag) / wait_scale) of it past that (estimate: a lag past the
  # 5 cm a waypoint is reached within, and half pace 0.6 m further, so that the
  # machine's slow swing does not stop the cycle; from the closed loop in lockstep).
  wait_lag: 0.1
  wait_scale: 0.6
