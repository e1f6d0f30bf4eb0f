"""The campaign default since session 8, ``variant='perspective'`` (attitude-compensated sizes, the size
rule on the image and the perspective-corrected size rates), on Table I grid points generated from the
grid's own parameters: no false alarm where the paper's rule alarms, the same C on collision courses, and
no NMAC induced on the four encounters that the later C and the checks' old floor turned into induced
NMACs (docs/campaign-table1.md, "Perspective-corrected size rates")."""

from __future__ import annotations

import dataclasses
import json

import pytest

from skysentry.sim.campaign import CampaignConfig, build_grid
from skysentry.sim.core import EncounterConfig, simulate_encounter
from skysentry.sim.sample import SampleConfig

_GRIDS: dict[str, list] = {}


def _encounter(variant, r, vi, cpa, beta, alpha, tau):
    if variant not in _GRIDS:
        _GRIDS[variant] = build_grid(CampaignConfig(variant=variant))
    for p in _GRIDS[variant]:
        key = (p["R_m"], p["V_i_mps"], p["cpa"], p["beta_h_deg"], p["alpha_v_deg"], p["tau_deg"])
        if key == (r, vi, cpa, beta, alpha, tau):
            return EncounterConfig.from_dict(json.loads(p["config_json"]))
    raise AssertionError("not a grid point")


def test_defaults():
    assert CampaignConfig().variant == "perspective" and SampleConfig().variant == "perspective"
    enc = _encounter("perspective", 10.0, 64.0, 20.0, 0.0, 30.0, 180.0)
    assert enc.camera.compensate_size and enc.decision["size_rates"] == "min"


# (R, V_i, CPA, beta, alpha, tau): C decided later than the paper's rule decides it, 190-200 m without
# avoidance; with the checks' floor of sessions 6-7 (1.5 NMAC radii at 2 s, none at 3 s) the `safe`
# manoeuvre ended at 123 / 152 / 122 / 51 m
LATER_C = [
    (10.0, 64.0, 20.0, -25.0, -15.0, 180.0),
    (10.0, 64.0, 20.0, 0.0, 30.0, 180.0),
    (10.0, 64.0, 20.0, 25.0, -15.0, 0.0),
    (10.0, 127.0, 20.0, 0.0, -15.0, 180.0),
]


@pytest.mark.parametrize("geom", LATER_C)
def test_no_induced_nmac_where_the_corrected_c_comes_later(geom):
    new, old = (
        simulate_encounter(_encounter("perspective", *geom)),
        simulate_encounter(_encounter("paper", *geom)),
    )
    assert new.decision == old.decision == "C"
    assert new.decision_time > old.decision_time  # the drift's share of the growth is not closing
    assert not new.nmac_no_avoid
    assert not new.nmac_avoid


# CPA = 120 grid points (miss distance 120 intruder sizes) where the paper's rule decides C — a false alarm —
# on the paper's camera and on the attitude-compensated one, and the default does not
FALSE_ALARMS = [
    (10.0, 37.0, 120.0, -75.0, -30.0, 180.0),
    (20.0, 52.0, 120.0, -50.0, 0.0, 180.0),
    (20.0, 256.0, 120.0, -75.0, -15.0, 180.0),
    (40.0, 222.0, 120.0, -75.0, 15.0, 180.0),
    (60.0, 205.0, 120.0, -75.0, -30.0, 90.0),
]


@pytest.mark.parametrize("geom", FALSE_ALARMS)
def test_no_false_alarm_at_cpa_120(geom):
    default = _encounter("perspective", *geom)
    image = dataclasses.replace(default, decision={**default.decision, "size_rates": "image"})
    assert simulate_encounter(_encounter("paper", *geom)).decision == "C"
    assert simulate_encounter(image).decision == "C"  # the image rule alarms on the same camera
    r = simulate_encounter(default)
    assert r.decision != "C" and not r.avoidance_started


@pytest.mark.parametrize("geom", [(1.2, 17.0, 0.0, -75.0, -30.0, 0.0), (60.0, 257.0, 0.0, 50.0, -30.0, 0.0)])
def test_collision_courses_decided_as_the_paper(geom):
    new, old = (
        simulate_encounter(_encounter("perspective", *geom)),
        simulate_encounter(_encounter("paper", *geom)),
    )
    assert new.decision == old.decision == "C"


def test_simulate_flies_the_campaign_default_and_names_the_variant(capsys):
    from skysentry.cli import main

    geom = [
        "--intruder-size",
        "20",
        "--speed",
        "52",
        "--cpa",
        "120",
        "--beta",
        "-50",
        "--alpha",
        "0",
        "--tau",
        "180",
    ]
    out = {}
    for variant in ("paper", "perspective", None):
        extra = [] if variant is None else ["--variant", variant]
        assert main(["simulate", *geom, *extra, "--json"]) == 0
        out[variant] = json.loads(capsys.readouterr().out)
    assert out["paper"]["decision"] == "C"  # the paper's false alarm
    assert out["perspective"]["decision"] != "C"
    assert out[None] == out["perspective"]  # the default is the campaigns' default
    assert main(["simulate", *geom, "--variant", "all"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skysentry: error: argument --variant")


def test_vision_campaign_variant(tmp_path, capsys):
    from skysentry.cli import main
    from skysentry.errors import InvalidValueError
    from skysentry.sim.vision_campaign import (
        VisionCampaignConfig,
        build_vision_grid,
        load_vision_campaign_config,
    )

    new, old = VisionCampaignConfig(), VisionCampaignConfig(variant="paper")
    assert new.variant == "perspective"
    enc_new = new.encounter(index=0, r=5.0, vi=25.0, cpa=0.0, beta=0.0, alpha=0.0)
    enc_old = old.encounter(index=0, r=5.0, vi=25.0, cpa=0.0, beta=0.0, alpha=0.0)
    assert enc_new.decision == {"size_rates": "min"} and enc_old.decision == {}
    assert json.loads(build_vision_grid(new)[0]["vision_json"])["compensate_size"] is True
    assert json.loads(build_vision_grid(old)[0]["vision_json"])["compensate_size"] is False
    # a configuration saved before the fields existed flew the paper's turn, camera and size rule, and
    # keeps the fingerprint it was saved with
    legacy = {k: v for k, v in old.to_dict().items() if k not in ("variant", "avoidance")}
    p = tmp_path / "old.json"
    p.write_text(json.dumps(legacy))
    cfg = load_vision_campaign_config(p)
    assert cfg.variant == "paper" and cfg.avoidance == "paper"
    assert cfg.fingerprint() == VisionCampaignConfig(variant="paper", avoidance="paper").fingerprint()
    with pytest.raises(InvalidValueError, match="variant: unknown value"):
        VisionCampaignConfig(variant="rectangle")
    out = tmp_path / "x"
    argv = [
        "campaign",
        "table1",
        "--perception",
        "vision",
        "--variant",
        "size-compensated",
        "--out",
        str(out),
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--variant: only 'paper' or 'perspective'" in err[0]
    assert not out.exists()
