# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""URDF in and out: a chain as DH, a calibrated URDF, Universal Robots calibrations."""
