# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The robot and its errors: description, robot and errors files, error layout, kinematics."""
