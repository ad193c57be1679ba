"""
The ROS 2 edge: the only sub-package that imports rclpy and ROS message packages.

``node`` (scrpe_node), ``parameters`` (its parameter checks, pure functions),
``messages`` (a correction as ROS messages), ``demo`` (scrpe_demo), ``spin`` (the one
main loop of both executables) and ``replay`` (scrpe replay's publisher side).
"""
