"""The master: loading and checking an SSP system, stepping it, its FMU state."""
