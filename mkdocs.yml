site_name: dobac-pin
site_description: >-
  Disturbance-observer-based actor-critic learning control (DOBAC) for any URDF arm, on
  Pinocchio: the method, the paper's two studies reproduced, defaults for any arm.
docs_dir: docs
site_dir: site
strict: true
# Every link between pages, and every #anchor, must resolve (strict turns these into errors).
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
# Plain .html links, so the built site also reads from the file system (file://), offline.
use_directory_urls: false
# The hooks (docs/hooks/) are build code, not pages: they are run, not published.
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/api_pages.py
  - docs/hooks/docstrings.py

extra_css:
  - stylesheets/extra.css   # code names in tables wrap between words only
theme:
  name: material
  font: false            # no Google Fonts: the built site fetches nothing
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    primary: indigo

nav:
  - Home: index.md
  - The method: method.md
  - Controllers: controllers.md
  - Reproduction: reproduction.md
  - The controller arena: arena.md
  - Tuning every controller: tuning.md
  - Any arm:
      - Defaults and results: defaults.md
      - Command line and TOML: cli.md
      - Sensors and model error: sensors.md
  - Architecture: architecture.md
  - Two physics engines: engines.md
  - Speed: speed.md
  - Sweeps and batches: sweeps.md
  - Learning that lasts: learning.md
  - Playback: playback.md
  - API reference:
      - Overview: api/index.md
      - dobac_pin.model: api/model.md
      - dobac_pin.reference: api/reference.md
      - dobac_pin.plant: api/plant.md
      - dobac_pin.control: api/control.md
      - dobac_pin.sim: api/sim.md
      - dobac_pin.studies: api/studies.md
      - dobac_pin.viz: api/viz.md
      - dobac_pin.cli: api/cli.md
      - Base modules: api/base.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.inlinehilite

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google    # prose, with Args:/Returns:/Raises: sections on the public API
            extensions:
              - docs/hooks/gain_docs.py  # each gains field described by its gain(meaning=...)
            docstring_options:
              warn_missing_types: false  # the signature shows the types
            show_source: false
            members_order: source
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            show_if_no_docstring: true
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            filters: ["!^_"]
