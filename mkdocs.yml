site_name: tendon-gym
site_description: Gymnasium environments of an antagonistic tendon-driven one-link manipulator
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  griffe_tendon.py
  results/results.md
  results/targets.md
  results-4s/*.md
theme:
  name: material
  features:
    - content.code.copy       # a copy button on every code block
    - navigation.sections
    - navigation.top
    - search.highlight
    - toc.follow
extra_css:
  - stylesheets/wide.css      # full-width tables and figures
markdown_extensions:
  - tables
  - pymdownx.highlight
  - pymdownx.superfences
  - toc:
      permalink: true
  - admonition
  - attr_list
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_full_path: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            docstring_style: null
            show_if_no_docstring: false
            show_attribute_values: false
            filters: ["!^_"]
            extensions:
              - docs/griffe_tendon.py:TendonDocs
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Overview: index.md
  - The environment: environment.md
  - The model: model.md
  - Baselines: baselines.md
  - Training and evaluation: training.md
  - Results: results.md
  - System identification: sysid.md
  - Using other libraries: libraries.md
  - Scaling out on Ray: scaleout.md
  - Speed: speed.md
  - Architecture: architecture.md
  - API reference: api.md
  - Changelog: changelog.md
  - Citing: citing.md
  - Research log: experiments.md
