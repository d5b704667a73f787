"""The README's two set-up commands stay true: CI runs exactly the README's test command, the
main command names a scene of the catalogue, and the README's Python example runs."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _bash_blocks(text: str) -> list[str]:
    return [b.strip() for b in re.findall(r"```bash\n(.*?)```", text, flags=re.S)]


def test_ci_runs_the_readme_test_command():
    blocks = _bash_blocks((ROOT / "README.md").read_text())
    assert len(blocks) >= 2
    main_cmd, test_cmd = blocks[0], blocks[1]
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert test_cmd in ci_lines, (test_cmd, ci_lines)
    assert "pytest" in test_cmd and "pip install" in test_cmd
    scene = re.search(r"slitcont run (\S+)", main_cmd).group(1)
    assert (ROOT / scene).is_file() and "pip install" in main_cmd


def test_readme_python_example_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, flags=re.S).group(1)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 - the README's own example
    graph = namespace["graph"]
    kinds = {p.kind: p for p in graph.points}
    assert abs(kinds["branch_point"].eps - 0.0505558989) < 1e-9
    assert (tmp_path / "bifurcation.json").is_file()
