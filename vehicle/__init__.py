"""shoal: vehicle."""
