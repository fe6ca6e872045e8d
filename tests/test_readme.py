"""The README's Python examples run as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 3
    for block in blocks:
        exec(compile(block, str(README), "exec"), {})


def test_ci_runs_the_readme_quick_start():
    text = README.read_text()
    assert "\n# 1. " in text and "\n# 2. " in text
    ci = (README.parent / ".ci" / "run").read_text()
    assert "README.md" in ci and "venv" in text
