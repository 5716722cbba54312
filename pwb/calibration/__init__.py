"""Calibration: background and white images, camera models, desk homography, lights."""
