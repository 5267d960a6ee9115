"""Data: one concept per file. Components are slotted dataclasses of numpy arrays."""
