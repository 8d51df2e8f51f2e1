"""Test helpers: independent oracles and process/port plumbing (not part of the package)."""
