"""Shared test helpers (plain modules, not test modules): imported by tests as ``helpers.<name>``."""
