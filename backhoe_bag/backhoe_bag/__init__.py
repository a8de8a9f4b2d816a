"""backhoe_bag: record the suite to rosbag2/MCAP bags; reindex, info, replay, plot."""
