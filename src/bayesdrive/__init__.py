"""bayesdrive: uncertainty-aware end-to-end driving experiments."""

__version__ = "0.1.0"
