"""Output files: written atomically (a temporary file in the same folder, then a rename),
so an interrupted run never leaves a half-written frame, snapshot or table."""
