"""report commands (placeholder until written)."""
