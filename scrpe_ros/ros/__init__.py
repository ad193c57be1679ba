# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS 2 edge: the only sub-package that imports rclpy and ROS message packages.

- ``node`` (scrpe_node; ``lifecycle_node``, scrpe_lifecycle_node, its managed form)
  and what it wires: ``joint_state_path`` (the hot path: its
  outputs are the rows of :data:`scrpe_ros.correction.outputs.OUTPUTS`, as the CDR bytes
  of :mod:`scrpe_ros.correction.cdr`, the encoder ``scrpe bag`` writes with),
  ``model_holder`` (the model and its replacement), ``command_compensation`` (joint
  commands), ``error_parameters``, ``live_parameters``, ``parameter_table``,
  ``parameters`` and ``settings`` (its parameters: sets while it runs, the table, pure
  checks, declaration), ``status``, ``diagnostics`` and
  ``markers`` (what it says), ``worker`` and ``later_answer`` (slow requests off the hot
  path);
- ``messages``: the message class of a type name;
- ``spin``: the one main loop of the executables; ``demo`` (scrpe_demo);
- the command line's ROS side: ``client`` (scrpe update-errors / show-errors),
  ``replay`` (scrpe replay's publisher), ``live_capture`` (live ``scrpe capture``),
  ``driven_capture`` (``scrpe capture --drive``: the robot moved to each posture).
"""
