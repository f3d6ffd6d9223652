# The documentation site: `make docs` builds it into out/site/ (mkdocs build --strict: a
# broken link, anchor or missing page fails); `make docs-serve` serves it with live reload
# (warnings shown, not fatal).
# Generated at build time by tools/docs_hooks.py: the front page (from README.md), the
# scenario fields (from cobra_drake/config/schema.py), the command reference (from the
# argparse parsers), the API pages (one per public module), the benchmark results (from
# benchmarks/results/*.json), the executed notebooks and the paper scenario's recording.
site_name: cobra_drake
site_description: Drake model-and-control workbench for COBRA, the tumbling snake robot
docs_dir: docs
site_dir: out/site
# Plain .html pages, so out/site/index.html browses from the disk (file://) too.
use_directory_urls: false

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - pymdownx.details
  - pymdownx.superfences
  - tables
  - toc:
      permalink: true

hooks:
  - tools/docs_hooks.py

plugins:
  - search
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      execute: false  # the executed copies of `make test` or `make notebooks` are rendered
      include_source: true
      cache_dir: out/.cache/mkdocs-jupyter
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            show_root_heading: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md  # generated from README.md
  - Getting started: getting-started.md
  - Commands: commands.md
  - Layout and the run path: architecture.md
  - The model: model.md
  - The tumbling scenario: tumbling.md
  - Scenario fields: scenario-fields.md
  - Energy, momentum and the kick: energy-and-kick.md
  - Topple thresholds: topple.md
  - Sweeps and Dask: sweeps.md
  - Contact estimation: contact-estimation.md
  - Snake to wheel: snake-to-wheel.md
  - Ground models: ground-models.md
  - Actuators and the stability law: actuators.md
  - Steering by posture: steering.md
  - Steering bound (oracle): steering-bound.md
  - Predictive bend: steering-predictive.md
  - Rough crater slopes: terrain.md
  - Performance: performance.md
  - Benchmarks: benchmarks.md
  - Physics checks: physics-checks.md
  - Claims audit: claims-audit.md
  # Filled by tools/docs_hooks.py: every notebooks/*.ipynb, executed, and one page per
  # public module of cobra_drake (new notebooks and modules appear by themselves).
  - Notebooks: notebooks/
  - API reference: api/
