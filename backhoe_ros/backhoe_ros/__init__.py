"""
backhoe_ros: what the suite's nodes do the same way, and the only place they do it.

:mod:`.plumbing`: starting and stopping a node, draining a subscription's queue,
diagnostics, declared parameters with descriptors, quiet publishers, and the CDR codec
of the 1 kHz messages.  No ROS-free core imports it.
"""
