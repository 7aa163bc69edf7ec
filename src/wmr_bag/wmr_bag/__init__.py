"""rosbag2-compatible MCAP bags: the recorder node, writing, reading and salvaging bags."""
