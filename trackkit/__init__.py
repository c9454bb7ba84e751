"""trackkit: disc golf throws measured from camera footage."""

__version__ = "0.1.0"
