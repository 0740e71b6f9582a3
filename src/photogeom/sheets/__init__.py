"""photogeom.sheets."""
