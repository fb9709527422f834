from __future__ import annotations

import pytest

import chase_escape


@pytest.fixture
def make_env():
    """Build envs and close them all at the end of the test."""
    made = []

    def _make(**kwargs):
        env = chase_escape.parallel_env(**kwargs)
        made.append(env)
        return env

    yield _make
    for env in made:
        env.close()


def _load_script(relative: str):
    """A repository script the package does not install (``tools/``, ``benchmarks/``), as a module."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def load_script():
    """:func:`_load_script`: ``load_script("benchmarks/learning_speed.py")``."""
    return _load_script


@pytest.fixture(scope="session")
def export_results():
    """The repository's export tool (``tools/export_results.py``)."""
    return _load_script("tools/export_results.py")
