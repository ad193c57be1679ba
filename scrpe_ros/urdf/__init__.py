"""URDF in and out: a chain as DH, a calibrated URDF, Universal Robots calibrations."""
