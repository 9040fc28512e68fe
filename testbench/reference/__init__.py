"""reference blocks."""
