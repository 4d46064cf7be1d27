site_name: solo-sim
docs_dir: docs
site_dir: site
strict: true
nav:
  - Home: index.md
  - User guide: user-guide.md
  - Controllers and the API: controllers.md
  - Scenario files: scenarios.md
  - The solo plant: solo-plant.md
  - ArduCopter SITL: sitl.md
  - Calibration report: calibration/calibration.md
  - Validation: validation.md
  - Findings: findings.md
  - The log: log.md
  - Reference: reference.md
  - Reliability: reliability.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
