"""The docstring examples of the baker's modules run as tests (the whole suite does not use
``--doctest-modules``; this module runs them for the baker's files only)."""

import doctest
import importlib

import pytest

MODULES = [
    "tangentkit.bake",
    "tangentkit.bake.api",
    "tangentkit.bake.rays",
    "tangentkit.bake.padding",
    "tangentkit.bake.driver",
    "tangentkit.bake.normal",
    "tangentkit.bake.procedural",
    "tangentkit.bake.height",
    "tangentkit.bake.position",
    "tangentkit.bake.hemisphere",
    "tangentkit.bake.ao",
    "tangentkit.bake.bent",
    "tangentkit.bake.thickness",
    "tangentkit.bake.curvature",
    "tangentkit.raycast",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in finder.find(module, name) if t.examples]
    for test in tests:
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"


def test_the_baker_has_examples_to_run():
    finder = doctest.DocTestFinder()
    count = sum(len(t.examples) for name in MODULES for t in finder.find(importlib.import_module(name), name))
    assert count >= 20
