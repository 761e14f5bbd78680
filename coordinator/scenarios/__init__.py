"""The built-in scenario files (``*.toml``), package data read by ``coordinator.scenario.builtin``."""
