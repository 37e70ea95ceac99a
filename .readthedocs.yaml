# Read the Docs builds the Sphinx site in docs/ (the same build as `make docs`, warnings are errors).
version: 2

build:
  os: ubuntu-24.04
  tools:
    python: "3.11"
  jobs:
    # The pinned torch first, as the Makefile does, so the package's range installs nothing more.
    pre_install:
      - pip install torch==2.13.0

sphinx:
  configuration: docs/conf.py
  fail_on_warning: true

python:
  install:
    - method: pip
      path: .
      extra_requirements:
        - docs
        - plot
