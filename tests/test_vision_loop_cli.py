"""``skysentry campaign ... --perception vision`` end to end (issue 6, item 3)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from skysentry.cli import main
from skysentry.sim.vision import VisionConfig
from skysentry.sim.vision_campaign import VisionCampaignConfig, load_vision_results


def _config(tmp_path: Path) -> Path:
    cfg = VisionCampaignConfig(
        sizes=(10.0,), speeds={10.0: (64.0,)}, cpas=(0.0,), betas=(0.0,), alphas=(0.0,), taus=(0.0,),
        t_before=10.0, t_after=1.0, batch_size=1, vision=VisionConfig(width=192, height=288),
    )  # fmt: skip
    path = tmp_path / "vision.json"
    path.write_text(json.dumps(cfg.to_dict()))
    return path


def test_campaign_cli_with_vision(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    argv = ["campaign", "table1", "--perception", "vision", "--vision-config", str(_config(tmp_path)),
            "--out", str(out), "--workers", "1", "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "vision: 1 encounters (1 run, 0 resumed)" in text and str(out / "summary.md") in text
    rows = load_vision_results(out).to_pylist()
    assert len(rows) == 1 and rows[0]["status"] == "ok" and rows[0]["perception"] == "vision"
    for name in ("campaign.json", "summary.csv", "summary.md", "report.html", "decision_vs_cpa.png"):
        assert (out / name).is_file(), name
    # a second run resumes
    assert main(argv) == 0
    assert "(0 run, 1 resumed)" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "needle"),
    [(["--variant", "rectangle"], "--variant"), (["--turbulence", "light"], "--turbulence")],
)
def test_campaign_cli_vision_bad_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], needle: str
) -> None:
    argv = ["campaign", "table1", "--perception", "vision", "--out", str(tmp_path / "o"), *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skysentry: error:") and needle in err[0]


def test_campaign_cli_rejects_unknown_perception(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["campaign", "table1", "--perception", "telepathy", "--out", "x"]) == 2
    assert "perception" in capsys.readouterr().err
