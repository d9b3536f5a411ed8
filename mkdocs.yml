# The documentation site: `make docs` builds it into site/ (tests/test_docs.py builds it with --strict).
site_name: squidflow
site_description: Regularised-Stokeslet flow and bacterial transport in the mantle cavity of the Hawaiian bobtail squid
docs_dir: docs
site_dir: site
strict: false

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - search.suggest
    - search.highlight
    - content.code.copy
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode

extra_css:
  - css/extra.css

# The site's build scripts are not pages (the committed results' data files are copied, and
# the results pages link to them).
exclude_docs: |
  *.py

# A draft built as a page but left out of the navigation (to be merged into 3d.md).
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
      # GitHub's anchors, so that a link to a heading works on the site and on GitHub alike
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.arithmatex:
      generic: true

# docs/hooks.py adds the generated configuration reference and the tutorial notebooks.
hooks:
  - docs/hooks.py

plugins:
  - search
  - mkdocs-jupyter:
      execute: !ENV [SQUIDFLOW_DOCS_EXECUTE, false]   # make docs runs the tutorials (outputs in the site); the tests build without
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            extensions:
              - docs/griffe_roles.py
            members_order: source
            show_source: false
            show_root_heading: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            merge_init_into_class: true
            docstring_section_style: table
            filters: public
            heading_level: 2

nav:
  - Getting started:
      - Overview: index.md
      - The live explorer: explore.md
  - Model:
      - Model decisions: model.md
      - Geometry files: geometry.md
      - Transport and metrics: transport.md
      - Swimming bacteria: motility.md
      - Finite depth (Brinkman): depth.md
      - Three dimensions (mrs3d): 3d.md
      - Geometry from SVG: geometry-svg.md
  - Studies:
      - The sweep and the analysis: study.md
  - Results & audit:
      - The paper's claims: reproduction.md
      - Ablation of the published code: ablation.md
      - Reproducibility: reproducibility.md
      - Committed results:
          - paper: results/paper/index.md
          - published-code: results/published-code/index.md
          - paper, fixed horizon: results/paper-fixed-horizon/index.md
          - published-code, converged: results/published-code-converged/index.md
          - motile: results/motile/index.md
          - one appendage pair in a channel: results/appendage-pair/index.md
          - finite depth: results/depth/index.md
          - finite depth, audit scorecard: results/depth/audit/scorecard.md
          - finite depth, h = 800 µm study: results/depth/audit/paper-depth-800/index.md
          - finite depth, h = 200 µm study: results/depth/audit/paper-depth-200/index.md
          - 3D against the 2D models: results/3d/index.md
          - 3D against the 2D models, spacing check: results/3d/spacing-check/index.md
          - bacteria in 3D against the 2D models: results/3d/bacteria/index.md
          - Audit scorecard: results/audit/scorecard.md
  # docs/hooks.py appends every notebook of docs/tutorials/ (and examples/small_study.ipynb)
  - Tutorials:
      - About the tutorials: tutorials/index.md
  - Reference:
      - Configuration: reference/configuration.md
      - Data formats: formats.md
      - API:
          - squidflow: reference/squidflow.md
          - squidflow.config: reference/config.md
          - squidflow.mrs: reference/mrs.md
          - squidflow.mrs3d: reference/mrs3d.md
          - squidflow.flow3d: reference/flow3d.md
          - squidflow.fields: reference/fields.md
          - squidflow.transport: reference/transport.md
          - squidflow.transport3d: reference/transport3d.md
          - squidflow.study: reference/study.md
  - Development:
      - Architecture: architecture.md
      - Testing: testing.md
      - Performance: performance.md
