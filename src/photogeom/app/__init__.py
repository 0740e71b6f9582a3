"""photogeom.app."""
