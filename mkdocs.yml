site_name: grandata
site_description: Early warning of slip events in sheared granular matter (LAMMPS DEM -> netCDF -> measures -> DLM -> events)
docs_dir: docs
theme:
  name: mkdocs
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
markdown_extensions:
  - tables
  - toc:
      permalink: true
validation:
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - User guide:
      - Install and test: guide/install.md
      - The demo: guide/demo.md
      - How grandata is built: guide/overview.md
      - Scene files: guide/scenes.md
      - The command line: guide/cli.md
      - The verbs, one by one: guide/verbs.md
      - When something goes wrong: guide/errors.md
      - Your files: guide/your-files.md
      - Data files: guide/data-files.md
      - Python: guide/python.md
      - Live early warning: guide/live.md
      - Scaling out: guide/scaling.md
      - Bring your own data, export: guide/interop.md
      - Notebooks: guide/notebooks.md
  - How to:
      - Add a measure: howto/add-a-measure.md
      - Add a model path: howto/add-a-model-path.md
      - Change how events are matched: howto/change-event-matching.md
      - Configure a scene: howto/scene-configuration.md
  - File reference: reference/files.md
  - Science notes:
      - The paper's analysis at paper scale: science/paper-scale.md
      - Forecast skill: science/skill.md
      - A fused warning (predict): science/prediction.md
      - Models on long runs: science/models.md
      - Choices the paper leaves open: science/choices.md
  - Benchmarks:
      - What is measured: benchmarks/index.md
      - Tables (generated): benchmarks/tables.md
  - Design notes: design.md
