"""Calibration: measurements, capture, pose planning, identification, compensation, sensitivity."""
