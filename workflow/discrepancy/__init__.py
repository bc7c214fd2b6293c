"""The model-discrepancy science: effect shapes, the diagnosis, the cause catalogue,
calibration, model improvement and synthetic measurements.
"""
