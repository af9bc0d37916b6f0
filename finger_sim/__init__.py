"""finger_sim: free-body finger joint simulator."""
__version__ = "0.1.0"
