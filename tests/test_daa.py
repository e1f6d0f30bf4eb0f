"""DAIDALUS .daa scenario files: units and axes, round trip, bad files, ``skysentry simulate``."""

from __future__ import annotations

import pytest

from skysentry.cli import main
from skysentry.errors import InputError
from skysentry.sim import EncounterConfig, ExplicitStates, simulate_encounter
from skysentry.sim.daa import DaaScenario, read_daa, write_daa

HEAD_ON = """NAME, sx, sy, sz, vx, vy, vz, time
unitless, [nmi], [nmi], [ft], [knot], [knot], [fpm], [s]
Ownship, 0.0, 0.0, 1000.0, 0.0, 38.8768898, 0.0, 0.0
Intruder, 0.0, 0.5399568, 1000.0, 0.0, -38.8768898, 0.0, 0.0
Ownship, 0.0, 0.0108, 1000.0, 0.0, 38.8768898, 0.0, 1.0
"""


def test_units_and_axes(tmp_path):
    p = tmp_path / "h.daa"
    p.write_text(HEAD_ON)
    sc = read_daa(p)
    s = sc.states
    assert sc.own_name == "Ownship" and sc.intruder_name == "Intruder"
    # y north, x east, z up -> NED; 1 nmi = 1852 m, 1 ft = 0.3048 m, 1 knot = 1852/3600 m/s
    assert s.own_pos == pytest.approx((0.0, 0.0, -304.8))
    assert s.intruder_pos == pytest.approx((1000.0, 0.0, -304.8), abs=1e-3)
    assert s.own_vel == pytest.approx((20.0, 0.0, 0.0), abs=1e-6)
    assert s.intruder_vel == pytest.approx((-20.0, 0.0, 0.0), abs=1e-6)


def test_round_trip(tmp_path):
    st = ExplicitStates(own_pos=(1.0, 2.0, -300.0), own_vel=(20.0, 1.0, 0.0),
                        intruder_pos=(900.0, -50.0, -320.0), intruder_vel=(-30.0, 5.0, 1.0))
    write_daa(tmp_path / "o.daa", DaaScenario("own", "intr", st, 0.0))
    back = read_daa(tmp_path / "o.daa")
    for n in ("own_pos", "own_vel", "intruder_pos", "intruder_vel"):
        assert getattr(back.states, n) == pytest.approx(getattr(st, n))


def test_daa_encounter_matches_section_iv_head_on(tmp_path):
    p = tmp_path / "h.daa"
    p.write_text(HEAD_ON)
    r = simulate_encounter(EncounterConfig(intruder_size=1.2, states=read_daa(p).states))
    assert r.t_cpa == pytest.approx(25.0, abs=1e-3) and r.cpa_true_m == pytest.approx(0.0, abs=1e-3)
    assert r.decision == "C" and r.min_sep_avoid_m > r.min_sep_no_avoid_m


@pytest.mark.parametrize(
    "text, msg",
    [
        ("NAME, lat, lon, alt, vx, vy, vz, time\nunitless,[deg],[deg],[ft],[knot],[knot],[fpm],[s]\na,1,1,1,1,1,1,0\nb,1,1,1,1,1,1,0\n", "geodetic"),
        ("NAME, sx, sy, vx, vy, vz, time\nunitless,[m],[m],[m/s],[m/s],[m/s],[s]\na,1,1,1,1,1,0\nb,1,1,1,1,1,0\n", "sz"),
        ("NAME, sx, sy, sz, vx, vy, vz, time\nunitless,[m],[m],[m],[m/s],[m/s],[m/s],[s]\na,1,1,x,1,1,1,0\nb,1,1,1,1,1,1,0\n", "not a number"),
        ("NAME, sx, sy, sz, vx, vy, vz, time\nunitless,[m],[m],[parsec],[m/s],[m/s],[m/s],[s]\na,1,1,1,1,1,1,0\nb,1,1,1,1,1,1,0\n", "unit"),
        ("NAME, sx, sy, sz, vx, vy, vz, time\nunitless,[m],[m],[m],[m/s],[m/s],[m/s],[s]\na,1,1,1,1,1,1,0\n", "expected"),
        ("NAME, sx, sy, sz, vx, vy, vz, time\nunitless,[m],[m],[m],[m/s],[m/s],[m/s],[s]\na,1,1,nan,1,1,1,0\nb,1,1,1,1,1,1,0\n", "finite"),
    ],
)
def test_malformed_files(tmp_path, text, msg):
    p = tmp_path / "bad.daa"
    p.write_text(text)
    with pytest.raises(InputError, match=msg):
        read_daa(p)


def test_cli_simulate_plot_and_errors(tmp_path, capsys):
    p = tmp_path / "h.daa"
    p.write_text(HEAD_ON)
    png = tmp_path / "h.png"
    assert main(["simulate", str(p), "--plot", str(png), "--json", "--intruder-size", "1.2"]) == 0
    assert png.stat().st_size > 1000 and '"decision": "C"' in capsys.readouterr().out
    bad = tmp_path / "bad.daa"
    bad.write_text("NAME\n")
    assert main(["simulate", str(bad)]) == 2
    assert "skysentry: error:" in capsys.readouterr().err
    assert main(["simulate", str(p), "--intruder-size", "-3"]) == 2
    assert "--intruder-size" in capsys.readouterr().err
    assert main(["simulate", str(tmp_path / "missing.daa")]) == 2


def test_section_iv_encounter_written_and_read_back(tmp_path):
    out = tmp_path / "enc.daa"
    assert main(["simulate", "--intruder-size", "5", "--speed", "25", "--cpa", "10", "--beta", "25",
                 "--save-daa", str(out)]) == 0
    cfg = EncounterConfig(intruder_size=5.0, intruder_speed=25.0, cpa=10.0, beta_h_deg=25.0)
    direct = simulate_encounter(cfg)
    back = simulate_encounter(EncounterConfig(intruder_size=5.0, states=read_daa(out).states))
    # the same straight lines: same closed-form CPA and time
    assert back.cpa_true_m == pytest.approx(direct.cpa_true_m, rel=1e-9, abs=1e-9)
    assert back.t_cpa == pytest.approx(direct.t_cpa, rel=1e-9)
    assert back.decision == direct.decision
