# Lever pattern SAE J1177 (the backhoe loader pattern) on a gamepad: left stick swing
# and boom, right stick bucket and stick.  SAE J1177 lays out a backhoe's controls: left
# lever forward boom down, back boom up, left swing left, right swing right; right lever
# forward stick out, back stick in, left bucket curl, right dump.
#
# axis: the index in sensor_msgs/Joy axes, here the Xbox layout of joy_linux (axes 0/1
# left stick x/y, 3/4 right stick x/y; 2 and 5 the triggers), which reports a stick
# pushed left or forward as +1.  sense: +1 when the axis' +1 moves the function its
# positive way -- swing left (theta_1 grows), boom up, stick out (the reach grows),
# bucket curl -- and -1 when it moves it the other way.  Another pad: copy this file,
# change the axes, and give its path as lever_pattern.
name: sae
levers:
  swing: {axis: 0, sense: 1}  # left stick left: swing left
  boom: {axis: 1, sense: -1}  # left stick forward: boom down
  stick: {axis: 4, sense: 1}  # right stick forward: stick out
  bucket: {axis: 3, sense: 1}  # right stick left: bucket curl
# The shoulder buttons of the same layout, for the deadman (deadman_button): LB 4, RB 5.
deadman_button: 4
