"""PTDRL."""
