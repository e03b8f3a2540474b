# pre-commit: `pip install pre-commit && pre-commit install` once; then every commit runs these on
# the files it changes. The hooks are "system" hooks: they run the ruff and mypy of the environment
# the project is installed in (`pip install -e '.[test]'`), so a commit needs no network and checks
# with the same versions as CI (.ci/run).
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: ruff-format
        name: ruff format
        entry: ruff format --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: mypy
        name: mypy ahrs_viz
        # the whole package, as CI checks it: mypy on single files misses what their callers see
        entry: mypy ahrs_viz
        language: system
        types: [python]
        files: ^ahrs_viz/
        pass_filenames: false
        require_serial: true
