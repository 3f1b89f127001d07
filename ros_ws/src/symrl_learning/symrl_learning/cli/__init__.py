"""Command lines: ``learn``, ``evaluate``, and ``collect`` (record a protocol run to a bag)."""
