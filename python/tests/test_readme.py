"""The README's Python example is examples/readme.py, which scripts/test.sh runs in a fresh
venv with the wheel alone."""

from __future__ import annotations

from conftest import ROOT


def test_readme_block_is_the_example():
    readme = (ROOT / "README.md").read_text()
    start = readme.index("### From Python")
    block = readme[readme.index("```python\n", start) + len("```python\n") :]
    block = block[: block.index("```")]
    assert block == (ROOT / "python" / "examples" / "readme.py").read_text()
    assert len(block.strip().splitlines()) <= 10
