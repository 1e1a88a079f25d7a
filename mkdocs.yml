site_name: mm-envs
site_description: Gymnasium and PettingZoo environments of 2-link mobile manipulators parking under a Lyapunov-based controller
repo_url: https://github.com/mm-envs/mm-envs
edit_uri: ""
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.arithmatex:
      generic: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            merge_init_into_class: true
            filters: ["!^_"]

nav:
  - Home: index.md
  - Environments:
      - Specification: environments.md
      - MMParking-v1: envs/mmparking.md
      - mm_parking_v1 (PettingZoo): envs/mm_parking_v1.md
      - Batched multi-agent env: envs/batched.md
      - Scenarios: scenarios.md
  - Model and controller: model.md
  - Results: results.md
  - Gallery: gallery.md
  - Performance: performance.md
  - Cluster runs: cluster.md
  - Architecture: architecture.md
  - API reference:
      - Scenarios and core: api/core.md
      - Environments: api/envs.md
      - Evaluation: api/eval.md
      - RL adapters: api/rl.md
      - Training and benchmark: api/lab.md
