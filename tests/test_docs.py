"""The documentation's runnable example runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_custom_escapee_example_runs():
    out = subprocess.run([sys.executable, str(ROOT / "docs/examples/custom_escapee.py")],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "ChaserEnv drew:" in out.stdout and "episodes 8:" in out.stdout


@pytest.mark.slow
def test_readme_python_blocks_run(tmp_path):
    text = (ROOT / "README.md").read_text()
    blocks = [b.split("```", 1)[0] for b in text.split("```python\n")[1:]]
    assert len(blocks) >= 2
    script = tmp_path / "readme.py"
    script.write_text("\n".join(blocks))
    cmd = [sys.executable, str(script)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr


def test_every_committed_policy_is_in_the_manifest():
    import json

    results = ROOT / "docs" / "results"
    manifest = json.loads((results / "manifest.json").read_text())["policies"]
    listed = {e["path"] for e in manifest}
    # a row folder holding a trainer checkpoint is a study row still training, committed with its
    # resume state so that a later run continues it (docs/study.md): not a result yet
    unfinished = {p.parent for p in results.rglob("checkpoint.npz")}
    on_disk = {str(p.relative_to(ROOT)) for p in results.rglob("*.npz")
               if not any(folder == p.parent or folder in p.parents for folder in unfinished)}  # fmt: skip
    assert on_disk == listed, f"unlisted: {sorted(on_disk - listed)}; missing: {sorted(listed - on_disk)}"
    keys = {"name", "path", "robot", "trainer", "preset", "command", "env_steps", "wall_clock_s", "machine"}
    for entry in manifest:
        assert keys <= set(entry), f"{entry['path']}: missing {sorted(keys - set(entry))}"


def _python_blocks(page: Path) -> list[str]:
    """The page's python blocks, in order, but those that say they are fragments."""
    import re

    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), re.S)
    return [b for b in blocks if not b.startswith("# fragment")]


@pytest.mark.parametrize("page", sorted(p.name for p in (ROOT / "docs").glob("*.md") if _python_blocks(p)))
def test_every_docs_pages_python_blocks_run_in_order_in_a_fresh_folder(tmp_path, page):
    script = tmp_path / "page.py"
    script.write_text("\n".join(_python_blocks(ROOT / "docs" / page)))
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
