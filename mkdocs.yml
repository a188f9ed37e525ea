# The reftraj documentation site: `mkdocs build --strict` (warnings are errors), offline.
# The tutorials (docs/tutorials/*.py) are run in quick mode by docs/hooks.py and rendered with
# their output and figures; results are cached in build/docs-cache (REFTRAJ_DOCS_CACHE).
site_name: reftraj
site_description: Smooth, fast, collision-free joint trajectories for robot arms
site_dir: build/site
docs_dir: docs
strict: true
use_directory_urls: false

theme:
  name: material
  font: false  # no Google Fonts fetch: the site builds and reads offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    primary: indigo

hooks:
  - docs/hooks.py

exclude_docs: |
  hooks.py
  _tutorials.py

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: true
            inherited_members: false
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false
            merge_init_into_class: true
            docstring_options:
              ignore_init_summary: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Tutorials:
      - Overview: tutorials/index.md
      - "1. The kinematic core": tutorials/01_core.md
      - "2. Paths, timing and the baselines": tutorials/02_baselines.md
      - "3. Your own learner": tutorials/03_custom_learner.md
      - "4. Training TD3": tutorials/04_training.md
      - "5. Goals and generalization": tutorials/05_goals.md
      - "6. The optimum as yardstick": tutorials/06_optimum.md
      - "7. Plots and the replay": tutorials/07_visualize.md
      - "8. The benchmark suite": tutorials/08_benchmarks.md
      - "9. Stable-Baselines3": tutorials/09_sb3.md
      - "10. Your own problem": tutorials/10_own_problem.md
  - Guides:
      - Executable motions: executable.md
      - The environment: environment.md
      - Learning: learning.md
      - The optimum: optimum.md
      - Robots: robots.md
      - Scenes from other tools: scenes.md
      - Our own task family: own_tasks.md
      - Visualization: visualization.md
      - Reliability: reliability.md
      - Benchmarks: benchmarks.md
  - Architecture: architecture.md
  - API reference:
      - reftraj: api/index.md
      - reftraj.bench: api/bench.md
      - reftraj.env: api/env.md
      - reftraj.learners: api/learners.md
      - reftraj.optimize: api/optimize.md
      - reftraj.plants: api/plants.md
      - reftraj.verify: api/verify.md
      - reftraj.viz: api/viz.md
