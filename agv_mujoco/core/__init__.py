"""Infrastructure every layer above may use: atomic file writes, run-folder locks and typed configuration values.

Nothing here knows about maps, worlds or learning; it is the floor the rest of the package stands on.
"""
