site_name: quadruped_dyn
site_description: Rigid-body dynamics of the dynamic walk of quadruped robots, on Pinocchio and ProxSuite
repo_name: quadruped_dyn
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
plugins:
  - search
  - mkdocs-jupyter:
      execute: true
      allow_errors: false
      include_source: true
      include: ["notebooks/*.ipynb"]
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
nav:
  - Home: index.md
  - User guide:
      - Command line: cli.md
      - Robots: robots.md
      - Results: results.md
      - Solvers: solvers.md
      - Gaits: gaits.md
      - Simulating a walk: simulation.md
      - Conventions: conventions.md
      - Visualisation: visualisation.md
      - Figures: figures.md
      - Sweeps: sweeps.md
      - Actuator sizing: sizing.md
      - Threads: threads.md
      - Speed and memory: performance.md
      - The trajectory file: trajectory-file.md
      - report.json: report-json.md
      - Limits of the inputs: limits.md
  - Developer guide:
      - Architecture: architecture.md
  - Notebooks:
      - The model and its projection: notebooks/01_model.ipynb
      - A trot's torques: notebooks/02_trot_torques.ipynb
      - The paper's criteria: notebooks/03_criteria.ipynb
      - Robots compared: notebooks/04_robots.ipynb
  - API reference:
      - Engine core: api/engine.md
      - Solvers: api/solvers.md
      - Planners: api/planners.md
      - Analysis: api/analysis.md
