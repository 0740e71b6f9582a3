"""photogeom.lab.render."""
