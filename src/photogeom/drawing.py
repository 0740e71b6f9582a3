"""The renderer-neutral picture model (filled in by the lab work)."""
