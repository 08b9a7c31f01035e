site_name: swarmfield
site_description: Multi-UAV formation flight with obstacle avoidance by artificial potential fields (DSA-AAPF and baselines)
docs_dir: docs
extra_css:
  - css/extra.css
theme:
  name: readthedocs
  highlightjs: false
nav:
  - Home: index.md
  - User guide: guide.md
  - Scenario reference: scenario.md
  - Worked examples: examples.md
  - Reproducing the paper: reproduction.md
  - Benchmarks: benchmarks.md
  - The safety filter: safety.md
  - Guidance through clutter: guidance.md
  - Flying the plans: flight.md
  - Architecture: architecture.md
  - The paper's equations: equations.md
  - Escaping traps: escape.md
  - Engines: engines.md
  - Testing: testing.md
  - Changelog: changelog.md
  - API reference: api.md
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            scoped_crossrefs: true
            show_submodules: false
            show_if_no_docstring: true
