# The documentation site: `mkdocs build --strict` (the `docs` extra installs what it needs).
# The reference pages cli.md, scenario-keys.md and solver-statuses.md are generated:
# `python docs/gen_reference.py` rewrites them (a unit test checks they are current).
site_name: ccmpc
site_description: Chance-constrained MPC for multi-UAV formation flight, solved in real time by C/GMRES
docs_dir: docs
strict: true
# the generator and the hook live beside the pages but are not pages
exclude_docs: |
  gen_reference.py
  hooks.py
hooks:
  - docs/hooks.py

theme:
  name: material
  features:
    - navigation.tabs
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - navigation.footer
    - search.suggest
    - search.highlight
    - content.code.copy
    - toc.follow
  palette:
    - media: "(prefers-color-scheme: light)"
      scheme: default
      primary: indigo
      accent: indigo
      toggle:
        icon: material/weather-night
        name: Dark mode
    - media: "(prefers-color-scheme: dark)"
      scheme: slate
      primary: indigo
      accent: indigo
      toggle:
        icon: material/weather-sunny
        name: Light mode

validation:
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            members_order: source
            show_root_heading: true
            show_root_full_path: false
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 2

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.superfences

extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

nav:
  - Home:
      - index.md
      - Getting started: getting-started.md
  - Tutorials:
      - tutorials/index.md
      - Reproduce the paper: tutorials/reproduce-the-paper.md
      - Your own scenario: tutorials/your-own-scenario.md
      - The solver on your own OCP: tutorials/solver-on-your-ocp.md
      - The controller in your own loop: tutorials/controller-in-your-loop.md
      - Sweeps on a cluster: tutorials/sweeps-on-a-cluster.md
      - Extending ccmpc: tutorials/extending-ccmpc.md
  - Reference:
      - reference/index.md
      - Command line: reference/cli.md
      - Scenario keys: reference/scenario-keys.md
      - Output files: reference/output-files.md
      - Solver statuses: reference/solver-statuses.md
      - Exit codes: reference/exit-codes.md
      - Python API: reference/api.md
  - Explanation:
      - explanation/index.md
      - The method: explanation/method.md
      - The solver: explanation/solver.md
      - Architecture: explanation/architecture.md
      - Neighbourhoods: explanation/neighbourhoods.md
      - Communication: explanation/communication.md
      - An uncertain world: explanation/uncertain-world.md
      - Where uncertainty matters: explanation/where-uncertainty-matters.md
      - Statistics: explanation/statistics.md
      - Viewing runs: explanation/viewing-runs.md
  - Results:
      - results/index.md
      - Paper reproduction: results/paper-reproduction.md
      - Experiments:
          - results/experiments.md
          - Table II in kind: results/experiments/table2.md
          - The claim grid: results/experiments/claim.md
          - The claim's baselines: results/experiments/claim-baselines.md
          - Communication: results/experiments/communication.md
          - Lossy communication: results/experiments/communication-lossy.md
          - Delta calibration: results/experiments/delta.md
          - RotorPy plant: results/experiments/rotorpy.md
          - Swarm of 20: results/experiments/swarm20.md
          - Where uncertainty matters: results/experiments/risk.md
      - Validation: results/validation.md
      - Benchmarks: results/benchmarks.md
