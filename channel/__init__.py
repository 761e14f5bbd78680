"""shoal: channel."""
