"""Command lines: ``learn``, ``evaluate`` and ``recover``."""
