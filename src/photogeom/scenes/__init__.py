"""photogeom.scenes."""
