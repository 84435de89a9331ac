"""Shared pytest configuration of the lowthrust tests."""


def pytest_configure(config):
    # ament_flake8 and ament_pep257 register their own markers; `linter` comes from
    # ament_lint, which the pip-installed wheels do not bring.
    config.addinivalue_line('markers', 'linter: a code style check (ament_lint)')
