"""The ROS side of the TTC-X base: QoS profiles built from the kinds in ``ttcx_core.names``,
``NodeHealth``, the ``run()`` main wrapper, network message conversion and the network server.
The only part of ttcx_core that imports rclpy."""
