# The docs site: `./install.sh --docs`, then `mkdocs serve` (http://127.0.0.1:8000) or
# `mkdocs build --strict` (into site/). tests/test_docs.py builds it with warnings as errors.
site_name: forehand
site_description: Proactive human-robot collaboration - hand forecasting, a D-TSPTW sequencer, a simulated and a real UR10e cell
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest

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
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - scripts/griffe_roles.py:SphinxRolesAsCode
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Workflows:
      - Solving TSPTW: solving.md
      - Forecasting hands: forecasting.md
      - The simulated cell: simulated-cell.md
      - Collaboration benchmark and real cells: collaboration.md
      - The real cell and calibration: real-cell.md
      - Recordings: recordings.md
  - Design: design.md
  - Results: results.md
  - Troubleshooting: troubleshooting.md
  - API reference:
      - sequencing: reference/sequencing.md
      - forecasting: reference/forecasting.md
      - hrc.cell: reference/cell.md
      - hrc.safety: reference/safety.md
      - hrc.planning: reference/planning.md
      - hrc.runtime, scenario, bench, reports: reference/runtime.md
      - robot and hands: reference/interfaces.md
