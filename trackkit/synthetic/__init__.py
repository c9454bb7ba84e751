"""Synthetic throw sessions with ground truth: the renderer behind ``trackkit sample``."""
