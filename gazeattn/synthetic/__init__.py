"""A synthetic driving world that writes the real formats."""
