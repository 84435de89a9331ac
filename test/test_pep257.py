"""Check the docstrings of the whole package with ament_pep257 (the ament convention)."""

from ament_pep257.main import main
import pytest

SOURCES = ['lowthrust_core', 'lowthrust_ros', 'test', 'bench', 'setup.py']
"""The package's own sources (not build trees such as out/ or a colcon workspace)."""


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=SOURCES)
    assert rc == 0, 'Found code style errors / warnings'
