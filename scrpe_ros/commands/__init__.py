"""Subcommands of the ``scrpe`` command line (see scrpe_ros.cli)."""
