"""The README's Python example runs and says what it claims."""

import re


def test_readme_python_example_runs(capsys, project_root):
    readme = project_root / "README.md"
    blocks = re.findall(r"```python\n(.*?)```", readme.read_text(), flags=re.S)
    assert blocks, "README.md has no python example"
    exec(compile(blocks[0], "README.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    focal, ratio = (float(v) for v in out[0].split())
    assert abs(focal - 994.978) < 5.0  # px: corners rounded to 0.1 px
    assert abs(ratio - 4 / 3) < 1e-3
    assert "accepted" in out[1]
    assert '"exterior_orientation"' in "\n".join(out[2:])
