# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The output stage: joint states in, corrected pose records, CDR bytes and health out."""
