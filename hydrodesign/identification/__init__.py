"""Identification and validation from measurement campaigns (seed Chapter 3, PHYSICS.md §5)."""
