site_name: fjr-codegen
site_description: Robust position/force control of constrained flexible-joint robots (Baspinar 2020), as generated C
docs_dir: docs
site_dir: site
strict: true
# Broken links, anchors included, are errors under `mkdocs build --strict`.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - attr_list
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  - toc:
      permalink: true
      # GitHub's anchors (unicode letters kept), so that links read the same in both places.
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 2
# The reference pages that are built from the code itself (the CLI's parser, the config reader's
# keys, the C header): docs/hooks.py.
exclude_docs: |
  hooks.py
hooks:
  - docs/hooks.py
nav:
  - Home: index.md
  - Tutorial:
      - Fig. 4 from a fresh clone: tutorial/fig4.md
      - Hardware limits and sensors: tutorial/hardware.md
      - Your own arm on a table: tutorial/your-arm.md
      - The C in firmware: tutorial/firmware.md
  - How-to guides:
      - Install into your project: how-to/install.md
      - Tune gains: how-to/tune.md
      - Run a campaign on Dask: how-to/campaigns.md
      - Check the bounds: how-to/bounds.md
      - Chains, surfaces, joint selection: how-to/surfaces.md
      - URDF arms in detail: urdf.md
      - Real contact: how-to/contact.md
      - MuJoCo as a second plant: how-to/mujoco.md
      - The 10 kHz loop: how-to/realtime.md
      - The loop's modes: how-to/modes.md
      - Identify your robot's model: how-to/identify.md
      - Status bits and exit codes: how-to/status-bits.md
  - Reference:
      - Config keys: reference/config.md
      - Shipped configs: reference/configs.md
      - Command line: reference/cli.md
      - Python API: reference/python.md
      - C API: reference/c-api.md
      - Outputs: reference/outputs.md
      - Layout and generated code: reference/layout.md
  - Explanation:
      - Equations to code: explanation/equations.md
      - Where we deviate from the paper: explanation/deviations.md
      - Values the paper leaves open: explanation/paper-values.md
      - Performance: explanation/performance.md
      - How the tests check it: explanation/tests.md
      - Libraries, and why: explanation/libraries.md
  - Changelog: changelog.md
