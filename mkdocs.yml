# The documentation site: make docs (mkdocs build --strict) writes it into site/. It builds offline: no plugin
# here fetches anything, and the theme uses the system's fonts.
site_name: viden
site_description: Reference implementation of ViDEN, a navigation policy trained with hand-held depth-camera demonstrations
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  img/*.py

theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false   # the signature carries the types; a few arguments take any object
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            heading_level: 2

markdown_extensions:
  - tables
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Results: results.md
  - Reference:
      - Data: data.md
      - Training: training.md
      - Evaluation: evaluation.md
      - Deployment: deploy.md
      - Formats: formats.md
      - Reliability: reliability.md
      - Design: design.md
  - Findings:
      - findings/index.md
      - Training:
          - findings/x0-prediction.md
          - findings/quick-collides-moderate.md
          - findings/demonstrator-heading.md
          - findings/realisable-operator.md
          - findings/search-memory.md
          - findings/obstacle-memory.md
          - findings/simplified-viden.md
          - findings/simplified-differences.md
          - findings/mirror-ceiling.md
          - findings/near-weight.md
          - findings/viden-cpu-model.md
          - findings/quick-1400-steps.md
          - findings/viden-m-quick.md
          - findings/viden-m-cpu.md
          - findings/passage-demos.md
          - findings/student-driven-demos.md
          - findings/indoor-operator.md
          - findings/viden-m-training-seed.md
      - Evaluation:
          - findings/held-noise.md
          - findings/reference-rows.md
          - findings/table1-cpu-budget.md
          - findings/table2-robustness.md
          - findings/finetune-indoor.md
          - findings/finetune-hallway.md
          - findings/paper-models-cpu.md
          - findings/stress-suite.md
          - findings/hard-level.md
          - findings/cpu-viden-paper-hard.md
          - findings/trial-noise.md
          - findings/hard-stands.md
          - findings/occluder-sightings.md
      - Deployment:
          - findings/safety-memory.md
          - findings/monitor-veto.md
          - findings/candidate-selection.md
          - findings/k8-latency.md
          - findings/backends.md
          - findings/runner-latency.md
          - findings/planner-time.md
  - API:
      - PolicyRunner: api/runner.md
      - The demo file: api/demofile.md
      - The scene format: api/scene.md
      - ViDEN: api/viden.md
