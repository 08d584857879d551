site_name: pdeanim
site_description: Bloor-Wilson PDE surfaces and seamless cyclic animation
repo_name: pdeanim
docs_dir: docs
site_dir: site
strict: false
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Conventions: conventions.md
  - Tutorials:
      - A surface from your own curves: tutorial-curves.md
      - Swimming fish: swimming.md
      - "Your own mesh: fit and transfer": fit-and-transfer.md
      - Walking and running: walking.md
      - The viewer: viewer.md
  - The PDE method: pde.md
  - File formats: formats.md
  - Gallery: gallery.md
  - Paper models vs defaults: models.md
  - Blender check: blender.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            heading_level: 3
