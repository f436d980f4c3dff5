site_name: drrs
site_description: Adaptive control of dual-rotor rotational systems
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

exclude_docs: |
  _hooks/

hooks:
  - docs/_hooks/nav.py

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn

markdown_extensions:
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            extensions:
              - docs/_hooks/sphinx_roles.py:SphinxRoles
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]

nav:
  - Home: index.md
  - Tutorials:
      - Reproduce the paper: tutorials/reproduce-paper.md
      - The physical plant and the paper's model: tutorials/gimbal-vs-paper.md
      - Write your own controller: tutorials/own-controller.md
      - Monte-Carlo at scale on Dask: tutorials/montecarlo-dask.md
      - Run a rig: tutorials/rig.md
      - Train an agent: tutorials/agent.md
  - Guides:
      - Commands and initial states: commands.md
      - Figures and animations: figures.md
      - Scenario files: scenarios.md
      - The sampled loop and the rig runtime: rig.md
      - Running on an Aero 2: aero2.md
      - The robust controller: robust.md
      - Speed and benchmarks: performance.md
      - Contributing: contributing.md
  - API reference:
      - Plant: api/plant.md
      - Control: api/control.md
      - Estimation: api/estimation.md
      - Simulation: api/simulation.md
      - Sampled loop: api/sampled.md
      - Rig effects: api/effects.md
      - Monte-Carlo and batches: api/montecarlo.md
      - Rig runtime: api/rig.md
      - Environment and interoperability: api/envs.md
      - Figures, animation, scenarios: api/figures.md
