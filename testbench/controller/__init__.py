"""controller blocks."""
