"""Developer tools (not part of the pipeline's import closure)."""
