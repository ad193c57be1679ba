# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""Subcommands of the ``scrpe`` command line (see scrpe_ros.cli)."""
