"""TTC-X recording and replay: rosbag2 (MCAP) bags of the graph's topics."""
