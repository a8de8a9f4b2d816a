"""
backhoe_ros: what the suite's nodes do the same way, and the only place they do it.

A module a job: :mod:`.spin` (starting and stopping a node, its executor),
:mod:`.endpoints` (quiet publishers, draining a subscription's queue, polled
subscriptions), :mod:`.diagnostics`, :mod:`.parameters` (declared with descriptors),
:mod:`.cdr` (the codec of the 1 kHz messages), :mod:`.qos` (what publishers offer),
:mod:`.messages` (types by name) and :mod:`.names` (every topic and status).  No ROS-free
core imports any but names and messages.
"""
