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
