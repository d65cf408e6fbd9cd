"""Task families: the artefacts loaded from ``models/<family>/``."""
