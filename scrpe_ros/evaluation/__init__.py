# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Numeric evaluation of a derived model: expression trees, tapes, compiled model, cache."""
