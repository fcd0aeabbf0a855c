# Release: the prebuilt FMUs for every platform, the sdist and the wheel, checked as a user gets
# them (tests/release: installed into a fresh venv outside the checkout, the examples, a suite, no
# C compiler), then published to PyPI as cosim-fmu on a version tag (PyPI's trusted publishing:
# the project's PyPI settings must name this repository and workflow).
name: release

on:
  push:
    tags: ["v*"]
  workflow_dispatch:

jobs:
  build:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install cosim with the cross compiler and the build tools
        run: python -m pip install -e ".[test]"
      - name: Prebuilt FMUs and loops for every platform, then the sdist and the wheel
        run: |
          cosim build-fmus --prebuilt
          python -m build
      - name: The release check of exactly these files (installed outside the checkout)
        run: COSIM_RELEASE_DIST=dist python -m pytest tests/release -v
      - uses: actions/upload-artifact@v4
        with:
          name: dist
          path: dist/

  publish:
    if: startsWith(github.ref, 'refs/tags/v')
    needs: build
    runs-on: ubuntu-latest
    environment: pypi
    permissions:
      id-token: write
    steps:
      - uses: actions/download-artifact@v4
        with:
          name: dist
          path: dist/
      - uses: pypa/gh-action-pypi-publish@release/v1
