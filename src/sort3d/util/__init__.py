"""Small helpers below every other layer (they import nothing from the rest of the package)."""
