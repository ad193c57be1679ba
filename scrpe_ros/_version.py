# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The package's version, written once: setup.py reads it, package.xml says the same."""

#: Part of every cache key; test/test_packaging.py checks it against package.xml and the
#: installed distribution. A constant, so that no command looks up the distribution.
__version__ = '0.1.0'
