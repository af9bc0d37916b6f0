"""finger_sim: free-body finger joint simulator."""
from .kernel_cache import use_source_keyed_cache as _use_source_keyed_cache

__version__ = "0.1.0"
# before any kernel module is imported: numba fixes each function's cache directory then
KERNEL_CACHE_DIR = _use_source_keyed_cache()
