# The same checks as `make test` and `make lint`: ruff lint, then ruff format --check.
# pip install pre-commit && pre-commit install
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff
      - id: ruff-format
        args: [--check]
