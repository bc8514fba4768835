"""`wtkit gen-data` (filled in by the data stage)."""
