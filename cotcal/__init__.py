"""cotcal: calibrate DEM contact parameters with LIGGGHTS."""

__version__ = "0.1.0"
