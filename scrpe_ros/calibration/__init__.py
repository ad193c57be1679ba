# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Calibration: measurements, capture, pose planning, identification, compensation, sensitivity."""
