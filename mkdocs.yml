site_name: pursuit_physics
site_description: 2D robot pursuit-evasion with rigid-body physics, tabular learning and PPO
repo_url: ""
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Using it:
      - Maps and formats: maps.md
      - Environments: environments.md
      - Training, evaluation and exploitability: training.md
      - Sweeps over seeds: sweeps.md
      - Videos and reports: videos.md
  - The physics: physics.md
  - The paper reproduction: paper.md
  - Tracking the unseen opponent: tracking.md
  - Deep learners (PPO): deep.md
  - Benchmarks: benchmarks.md
  - Limits: limits.md
  - Extending: extending.md
  - Development: development.md
  - API reference: api.md
  - Changelog: changelog.md
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
hooks:
  - mkdocs_hooks.py  # the home page is the README (docs/index.md includes it), its links made the site's
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            members_order: source
            show_root_heading: true
            heading_level: 2
