site_name: manipctl
site_description: >-
  Robust trajectory-tracking control of robot manipulators: the letter "Finite-time nonlinear
  H-infinity control of robot manipulators with prescribed performance" reproduced and checked,
  its comparison laws, URDF arms, MuJoCo cross-checks and Monte Carlo studies.
docs_dir: docs
site_dir: build/site
# every page, link and anchor is checked: `make docs` builds with --strict
validation:
  omitted_files: info      # docs/laws/*.md are reached from reading/laws.md
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The letter:
      - Reproduction: reproduction.md
      - Reading of the letter: reading/letter.md
      - Reading of the comparison laws: reading/laws.md
  - The comparison: comparison/report.md
  - Tuning by optimization: tuning.md
  - Studies: studies.md
  - Batches and the CUDA kernel: gpu.md
  - Reference trajectories: trajectories.md
  - Writing your own controller: own-controller.md
  - Plants: plants.md
  - Architecture: architecture.md
  - Outside manipctl's loop:
      - The law as a policy: policy.md
      - MuJoCo as the plant: mujoco.md
      - A gymnasium environment: gym.md
      - A law as a C library: export.md
  - Notebooks:
      - The letter's run: notebooks/letter_run.ipynb
      - Writing a law and comparing it: notebooks/own_law.ipynb
      - Monte Carlo into pandas: notebooks/montecarlo_pandas.ipynb
      - The law in a MuJoCo loop: notebooks/mujoco_loop.ipynb
  - Reference:
      - Python API: reference/api.md
      - Command line: reference/cli.md

plugins:
  - search
  # examples/notebooks/ (docs/notebooks links to it), shown with the outputs they were saved
  # with: `make test` runs them (nbmake), the site does not run them again
  - mkdocs-jupyter:
      execute: false
      include: ["notebooks/*.ipynb"]
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 3
            members_order: source
            docstring_style: google
            separate_signature: true
            show_signature_annotations: true
            filters: ["!^_"]

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - mkdocs-click
