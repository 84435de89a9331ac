"""Lint the whole package with ament_flake8 (99 columns, single quotes, Google imports)."""

from ament_flake8.main import main_with_errors
import pytest

SOURCES = ['lowthrust_core', 'lowthrust_ros', 'test', 'bench', 'setup.py']
"""The package's own sources (not build trees such as out/ or a colcon workspace)."""


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    rc, errors = main_with_errors(argv=SOURCES)
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)
