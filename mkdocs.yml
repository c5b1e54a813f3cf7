site_name: springwing-jax
site_description: Fast, exact and differentiable physics of resonant spring-wing flapping flight, in JAX.
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow
  palette:
    - scheme: default
      primary: white
      accent: indigo
  font: false  # no Google Fonts: the site builds and reads offline

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_signature_annotations: false
            separate_signature: true
            members_order: source
            heading_level: 3
            show_bases: true
            merge_init_into_class: true
            show_if_no_docstring: true
            filters: ["!^_"]

hooks:
  - docs/hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: "#"
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.arithmatex:
      generic: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

not_in_nav: |
  figures/REPORT.md

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - An efficiency map: tutorials/efficiency-map.md
      - Resonance and Q: tutorials/resonance.md
      - Optimal springs by gradient: tutorials/optimal-springs.md
      - Analysing measured trials: tutorials/measured-trials.md
      - Fitting a rig's parameters: tutorials/fitting.md
      - Transients, step response, external flow: tutorials/transients.md
      - 'A stiffening spring: folds and hysteresis': tutorials/continuation.md
      - Self-excited flight: tutorials/self_excited.md
  - Guides:
      - Sweep files: sweeps.md
      - Reproducing the paper: paper.md
      - The paper's validation report: figures/REPORT.md
  - Background:
      - The model: model.md
      - How it works, and conventions: method.md
      - Architecture: architecture.md
      - Performance: performance.md
      - Reliability and testing: reliability.md
  - Reference:
      - Command line: cli.md
      - Python API:
          - Models: api/models.md
          - One operating point: api/point.md
          - Resonance and optimal springs: api/analyses.md
          - Transients and stability: api/dynamics.md
          - Self-excited flight: api/self-excited.md
          - Sweeps: api/sweep.md
          - Measured trials: api/experiment.md
          - Closed forms and physics: api/closed-forms.md
          - Figures and plots: api/figures.md
