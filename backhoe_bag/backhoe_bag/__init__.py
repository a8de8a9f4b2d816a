"""backhoe_bag: record the suite to rosbag2/MCAP bags (issue 5, in progress)."""
