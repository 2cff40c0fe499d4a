site_name: drillopt
site_description: Drill-string dynamics under uncertainty and robust drilling setpoints
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  gen_reference.py
nav:
  - Home: index.md
  - The model: model.md
  - The optimisation problem: optimization.md
  - The lateral side: lateral.md
  - Flow physics checked: flow_physics.md
  - Uncertain inputs: uncertainty.md
  - "The seed's dispersions, attributed": dispersions.md
  - Tutorials:
      - One run: tutorials/run.md
      - A Monte Carlo study: tutorials/montecarlo.md
      - An operating map: tutorials/map.md
      - A robust study: tutorials/robust.md
  - Reference:
      - Case file: reference/case-file.md
      - Study file: reference/study-file.md
      - Python API: reference/api.md
      - "Reports: units, keys and signs": reference/output.md
validation:
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            heading_level: 2
