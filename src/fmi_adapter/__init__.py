"""Thin helpers shared by the project's pythonfmu adapters (the physics lives elsewhere)."""
