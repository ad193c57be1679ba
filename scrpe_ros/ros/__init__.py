"""
The ROS 2 edge: the only sub-package that imports rclpy and ROS message packages.

``node`` (scrpe_node; its outputs are the rows of :data:`scrpe_ros.correction.outputs.OUTPUTS`,
as the CDR bytes of :mod:`scrpe_ros.correction.cdr`, the encoder ``scrpe bag`` writes with),
``messages`` (the message class of a type name), ``parameters`` (its parameter checks, pure
functions), ``diagnostics`` and ``markers``, ``demo`` (scrpe_demo), ``spin`` (the one
main loop of both executables), ``replay`` (scrpe replay's publisher side) and
``client`` (scrpe update-errors / show-errors).
"""
