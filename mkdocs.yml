site_name: udqd
site_description: User driven quality diversity — MAP-Elites with a model of the designer's selection
repo_url: https://github.com/udqd/udqd
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/
nav:
  - Home: index.md
  - Design: design.md
  - Your first hand selection: first-hand-selection.md
  - The shop window for your own task: shop-window.md
  - Your own expensive simulator: expensive.md
  - udqd and pyribs: pyribs.md
  - Expensive evaluations (SAIL): sail.md
  - The selection model on large archives: model-scale.md
  - Airfoils (NeuralFoil, XFOIL): airfoil.md
  - Running the experiments: experiments.md
  - "The paper's open questions": results/open-questions.md
  - API reference:
      - Tasks: api/tasks.md
      - Archives: api/archives.md
      - MAP-Elites: api/map_elites.md
      - SAIL: api/sail.md
      - Design session and selections: api/session.md
      - Selection model (UDHM): api/udhm.md
      - Maze: api/maze.md
      - Pictures: api/plot.md
      - Command line: api/cli.md
      - Experiments: api/experiments.md
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [python]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false  # "a, b: ..." documents several parameters at once
            show_source: false
            show_root_heading: true
            members_order: source
            filters: public
            merge_init_into_class: true
            extensions:
              - docs/hooks/sphinx_roles.py:SphinxRoles
