"""The README's Python example runs as printed (on a generated video named as in the example)."""

from __future__ import annotations

import re
from pathlib import Path

from skysentry.detect.synthetic import make_sequence
from skysentry.video import write_video

ROOT = Path(__file__).resolve().parents[1]


def _python_blocks(md: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", md.read_text(), flags=re.S)


def test_readme_python_example_runs(tmp_path, monkeypatch, capsys) -> None:
    blocks = _python_blocks(ROOT / "README.md")
    assert blocks, "README has no python example"
    frames, truth = make_sequence((120, 160), 120, seed=2)
    write_video(tmp_path / "flight.mkv", frames, fps=25)
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {"__name__": "__readme__"})
    out = capsys.readouterr().out.split("\n")
    lines = [line.split() for line in out if line.strip()]
    # the example streams every frame and prints "frame rule row col statistic" per declaration; the
    # shipped real-profile thresholds come from real clutter (docs/evaluation.md) and need not fire on
    # this dim synthetic target — where one does, it is at the target
    assert lines and lines[-1] == ["frames", "120"]
    declared = lines[:-1]
    assert all(len(d) == 5 for d in declared)
    for frame, _rule, row, col, _stat in declared:
        k = int(frame) - 1  # frames are counted from 1 by the detector
        assert truth["present"][k]
        assert abs(int(row) - truth["row"][k]) <= 4 and abs(int(col) - truth["col"][k]) <= 4
