"""DataModules and readers of the real formats."""
