"""The runnable examples in the metrics' docstrings run and print what they say."""

import doctest
import importlib

import pytest


@pytest.mark.parametrize("name", ["agreement", "bad_pixels", "depth", "edges", "reference"])
def test_docstring_examples(name):
    module = importlib.import_module(f"mestereo.metrics.{name}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
