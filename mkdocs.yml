# The documentation site: the pages of docs/ and the API reference built from the numpydoc
# docstrings by mkdocstrings. `make docs` builds it into site/ with warnings as errors
# (`mkdocs build --strict`, also part of `make test`).
site_name: photogeom
site_description: >-
  The geometry of photogrammetry and remote sensing: van den Heuvel's (1997) orientation from
  a parallelogram and Grabmaier's ITC teaching sheets as a web lab.
docs_dir: docs
site_dir: site
repo_url: null
edit_uri: ""
strict: true
# The griffe extension of the API reference lives beside its pages; it is not a page.
exclude_docs: |
  *.py
theme:
  name: readthedocs
  navigation_depth: 3
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - fenced_code
plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/api/_sphinx_roles.py
            docstring_style: numpy
            docstring_section_style: table
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_if_no_docstring: false
            heading_level: 2
nav:
  - Home: index.md
  - User guide:
      - Conventions: conventions.md
      - "Orientation from a parallelogram": parallelogram.md
      - "Several parallelograms, one camera": cameras.md
      - "Millions of photos: Dask": dask.md
      - The refinement: refinement.md
      - Stereo: stereo.md
      - Remote sensing: remote_sensing.md
      - "Transformations and geodesy": transformations_geodesy.md
      - "The lab: sheets and export": lab.md
      - "The lab in the browser": app.md
      - "Teaching with the lab": classroom.md
      - The parallelogram in the lab: parallelogram_lab.md
      - "Matching a camera to a photo": photo.md
      - "The camera in Blender, COLMAP and OpenCV": export.md
  - References: references.md
  - API reference:
      - api/index.md
      - photogeom: api/photogeom.md
      - photogeom.parallelogram: api/parallelogram.md
      - photogeom.core: api/core.md
      - photogeom.imaging: api/imaging.md
      - photogeom.export: api/export.md
      - photogeom.remote_sensing: api/remote_sensing.md
      - photogeom.geodesy: api/geodesy.md
      - photogeom.errors: api/errors.md
      - photogeom.lab: api/lab.md
      - photogeom.cli: api/cli.md
