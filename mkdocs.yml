site_name: skelsph
docs_dir: docs
site_dir: site
strict: true
nav:
  - Home: index.md
  - Equations: equations.md
  - Case files: cases.md
  - Metrics: metrics.md
  - Tutorials:
      - Reproduce the paper's figures: tutorials/paper-figures.md
      - Add a case: tutorials/add-a-case.md
      - Track a regression: tutorials/regressions.md
exclude_docs: |
  gen_reference.py
  make_front_figure.py
