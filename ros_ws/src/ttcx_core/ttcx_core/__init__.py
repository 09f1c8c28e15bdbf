"""TTC-X base package: what every other package shares (see docs/architecture.md).

Pure Python (numpy and yaml at most at a module's top); the ROS side lives in ``ttcx_core.ros``,
the only place here that imports rclpy.
"""
