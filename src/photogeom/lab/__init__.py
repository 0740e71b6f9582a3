"""photogeom.lab: Grabmaier's animated teaching sheets as a web app (``photogeom lab``).

Installed with the extra ``pip install "photogeom[lab]"``. Every picture flows the same way:
parameters -> scene (3-D polylines, :mod:`~photogeom.lab.scenes`) -> cameras -> a
renderer-neutral :mod:`~photogeom.lab.drawing` -> a renderer (:mod:`~photogeom.lab.render`:
Plotly for the app, matplotlib for figures, movies); :mod:`~photogeom.lab.sheets` declares
the sheets and :mod:`~photogeom.lab.app` serves them.
"""
