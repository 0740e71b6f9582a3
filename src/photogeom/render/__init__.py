"""photogeom.render."""
