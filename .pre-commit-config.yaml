# The checks of `make lint` before every commit (`.venv/bin/pre-commit install`). Local hooks
# that call the tools installed in .venv/ from requirements/lock.txt: the same versions as
# make test and CI, and nothing is downloaded. `make test` creates .venv/ first.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy (the whole package, as configured in pyproject.toml)
        entry: .venv/bin/mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false
      - id: lint-imports
        name: import-linter contracts
        entry: .venv/bin/lint-imports
        language: system
        types: [python]
        pass_filenames: false
