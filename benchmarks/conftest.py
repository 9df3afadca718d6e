"""Benchmarks are not part of `make test` (testpaths = tests). Run them with

    .venv/bin/python -m pytest benchmarks --benchmark-autosave

and compare with the previous saved run with ``--benchmark-compare --benchmark-compare-fail=median:25%``.
"""
