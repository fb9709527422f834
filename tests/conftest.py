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


@pytest.fixture(scope="session")
def export_results():
    """The repository's export tool (``tools/export_results.py``), which the package does not install."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "tools" / "export_results.py"
    spec = importlib.util.spec_from_file_location("export_results", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
