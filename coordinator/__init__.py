"""shoal: coordinator."""
