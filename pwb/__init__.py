"""pwb: the Perceptive Workbench pipeline.

Frames come from a backend (``pwb.backends``), are calibrated, segmented, then go to
tracking, pointing or reconstruction and out to clients. This package imports neither
``twin`` nor ``drivers``: it depends on the device protocols alone.
"""

__version__ = "0.1.0"
