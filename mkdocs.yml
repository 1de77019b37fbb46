site_name: curious_bench
site_description: A JAX/Brax/MJX benchmark for intrinsically motivated modular multi-goal RL (CURIOUS)
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Tasks: tasks.md
  - Agents: agents.md
  - Running: running.md
  - Results:
      - Reading the results: results.md
      - "quick leaderboard": leaderboard/quick/leaderboard.md
      - "allocation v2 leaderboard": leaderboard/allocation-v2/leaderboard.md
      - "allocation v1 leaderboard": leaderboard/allocation/leaderboard.md
      - "Perturbation (finding 5)": perturbation.md
      - "perturbation leaderboard": leaderboard/perturbation/leaderboard.md
      - "develop v2 leaderboard": leaderboard/develop-v2/leaderboard.md
      - "develop v1 leaderboard": leaderboard/develop/leaderboard.md
      - "Scaling study (reduced): results": leaderboard/scaling/reduced/results.md
      - "Scaling study (reduced): cost": leaderboard/scaling/reduced/cost.md
      - "Scaling study (allocation): results": leaderboard/scaling/allocation/results.md
      - "Scaling study (allocation): cost": leaderboard/scaling/allocation/cost.md
      - "Learnability (one module alone)": leaderboard/learnability/README.md
      - "Legacy learnability records": leaderboard/legacy/learnability/leaderboard.md
  - Fidelity: fidelity.md
  - Performance: performance.md
  - Reproducibility: reproducibility.md
  - API reference: api.md
hooks:
  - tools/docs_hooks.py
extra_css:
  - stylesheets/extra.css
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:  # generated tables embedded in hand-written pages (the home page)
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            show_if_no_docstring: true  # dataclass fields: a config's fields are its API
            show_signature_annotations: true
            separate_signature: true
          # tasks/ and baselines/ are installed as curious_bench.tasks / .baselines (a
          # package-dir mapping griffe cannot follow): read them from the source folders,
          # as the top-level packages `tasks` and `baselines`.
          paths: [.]
