"""Behaviour: one stage (or one feature's plugin) per file, written on the public API."""
