"""The bad-input table of ``tests/test_bad_input.py``: one row per case, data only.

A row is ``Case(argv, files, expect)``: the command line (split like a shell would), the files to create
in a fresh empty folder first (name → kind, see :data:`FILE_KINDS` in the test module; a name ending in
``/`` is a folder), and a substring the single ``skysentry: error:`` line must contain (the option or
the file it names). Every case must exit with status 2 and leave the folder exactly as it was.

Families (``VALUE_FAMILIES``) expand one option over a list of bad values: add a command's option with
its bad values there, or a one-off row to ``ONE_OFF``. New commands add their rows the same way.
"""

from __future__ import annotations

import shlex
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Case:
    argv: tuple[str, ...]
    files: dict[str, str] = field(default_factory=dict)
    expect: str = ""
    rc: int = 2
    #: ``module:function=interrupt|enospc`` (or ``module:Class.method``): it raises KeyboardInterrupt
    #: (status 130) or a full disk (OSError ENOSPC) when called, i.e. in the middle of the command
    inject: str = ""

    @property
    def id(self) -> str:
        where = f" <{self.inject.rsplit('.', 1)[-1]}>" if self.inject else ""
        return " ".join(self.argv)[:90] + where


def C(cmd: str, expect: str, *, inject: str = "", **files: str) -> Case:
    """A row: ``cmd`` (shell syntax), the expected substring, files as ``name=kind`` (``__`` → ``.``,
    ``_D`` suffix → a folder)."""
    fs = {k.replace("__", ".").replace("_D", "/"): v for k, v in files.items()}
    rc = 130 if inject.endswith("=interrupt") else 2
    return Case(tuple(shlex.split(cmd)), fs, expect, rc, inject)


# Inputs every family below can rely on.
FRAMES = {"frames/": "frames"}  # a folder of 4 PNG frames 24×32
TRACK = {"track.csv": "track"}  # a valid decide track
DAA = {"enc.daa": "daa"}  # a valid two-aircraft .daa scenario
DATASET = {"ds/": "dataset"}  # a valid one-sequence data set
FRAMES_KW = {"frames_D": "frames"}  # the same, as C()'s keyword arguments
TRACK_KW = {"track__csv": "track"}
DATASET_KW = {"ds_D": "dataset"}

NUMBER_JUNK = ("abc", "nan", "inf", "-inf", "1e400", "")
PROB_BAD = ("-0.1", "1.5", "nan", "inf", "abc", "1e400")
POS_BAD = ("0", "-1", "nan", "inf", "abc", "-1e-9")
NONNEG_BAD = ("-1", "nan", "inf", "abc")
INT_POS_BAD = ("0", "-1", "abc", "2.5", "1e3", "nan")
INT_NONNEG_BAD = ("-1", "abc", "2.5", "nan")
SEED_BAD = ("-1", "abc", "1.5", "99999999999999999999999")
SIZE_BAD = ("-64x48", "0x0", "64", "abcxdef", "100000x100000", "64x48x3", "2x2")

# (command prefix, files, option, bad values, expected substring)
VALUE_FAMILIES: list[tuple[str, dict[str, str], str, tuple[str, ...], str]] = [
    # detect
    ("detect frames", FRAMES, "--p-enter", PROB_BAD, "--p-enter"),
    ("detect frames", FRAMES, "--p-exit", PROB_BAD, "--p-exit"),
    ("detect frames", FRAMES, "--scale", ("-1", "nan", "inf", "abc", "1e39", "1e300"), "--scale"),
    ("detect frames", FRAMES, "--p-stay", ("2", "-1", "abc", "nan"), "--p-stay"),
    ("detect frames", FRAMES, "--se", ("rect:4", "rect:0", "disk:200", "blob", "rect:3x4", "rect:-1"), "se"),
    ("detect frames", FRAMES, "--polarity", ("up", "", "DARK"), "polarity"),
    ("detect frames", FRAMES, "--sky", ("maybe", "on", ""), "--sky"),
    (
        "detect frames",
        FRAMES,
        "--threshold",
        (
            "greedy1=-1",
            "greedy1=2",
            "greedy2=1.5",
            "greedy2=-3",
            "isd=2",
            "isd=-0.1",
            "isd_log10=-1",
            "bogus=1",
            "greedy1",
            "greedy1=abc",
            "greedy1=nan",
            "greedy1=inf",
            "=0.5",
        ),
        "--threshold",
    ),
    ("detect frames", FRAMES, "--plot", ("out.xyz", "out", "out.png/", "out.gif"), "--plot"),
    # thresholds
    ("thresholds", {}, "--focal-px", POS_BAD, "--focal-px"),
    # beyond the physical ranges the derivation fails inside, where the error could not name the option
    ("thresholds", {}, "--focal-px", ("1e7", "1e300"), "--focal-px"),
    ("thresholds", {}, "--dt", ("1e-320", "1e-5", "61"), "--dt"),
    ("thresholds", {}, "--uav-speed", ("1001", "1e26"), "--uav-speed"),
    ("thresholds", {}, "--kb-exponent", ("-1", "11", "1e26"), "--kb-exponent"),
    ("thresholds", {}, "--t-xdel-t0", ("0", "1e26"), "--t-xdel-t0"),
    ("decide track.csv", TRACK, "--kb-exponent", ("-1", "11"), "--kb-exponent"),
    ("thresholds", {}, "--dt", POS_BAD, "--dt"),
    ("thresholds", {}, "--uav-size", POS_BAD, "--uav-size"),
    ("thresholds", {}, "--ga-size", POS_BAD, "--ga-size"),
    ("thresholds", {}, "--uav-separation", ("-1", "nan", "inf", "abc"), "--uav-separation"),
    ("thresholds", {}, "--ga-separation", ("-1", "nan", "inf", "abc"), "--ga-separation"),
    ("thresholds", {}, "--uav-speed", ("0", "-5", "nan", "abc"), "--uav-speed"),
    ("thresholds", {}, "--ga-speed", ("0", "-5", "nan", "abc"), "--ga-speed"),
    ("thresholds", {}, "--turn-time", POS_BAD, "--turn-time"),
    ("thresholds", {}, "--t-cdec-round", NONNEG_BAD, "--t-cdec-round"),
    ("thresholds", {}, "--s-lim0-round", NONNEG_BAD, "--s-lim0-round"),
    ("thresholds", {}, "--cpa-c", POS_BAD, "--cpa-c"),
    ("thresholds", {}, "--horizon", ("0", "1", "-3", "2.5", "abc"), "--horizon"),
    ("thresholds", {}, "--kb-exponent", ("nan", "inf", "abc"), "--kb-exponent"),
    ("thresholds", {}, "--r-max", ("0", "-1", "nan", "abc"), "--r-max"),
    ("thresholds", {}, "--kb-max", ("0", "-1", "nan", "abc"), "--kb-max"),
    # decide
    ("decide track.csv", TRACK, "--focal-px", POS_BAD, "--focal-px"),
    ("decide track.csv", TRACK, "--horizon", ("0", "1", "-3", "2.5", "abc"), "--horizon"),
    ("decide track.csv", TRACK, "--s-lim0", ("-1", "nan", "inf", "abc"), "--s-lim0"),
    ("decide track.csv", TRACK, "--cpa-c", POS_BAD, "--cpa-c"),
    ("decide track.csv", TRACK, "--rule", ("bogus", ""), "--rule"),
    ("decide track.csv", TRACK, "--size-rule", ("bogus",), "--size-rule"),
    ("decide track.csv", TRACK, "--x-lim", ("-1", "nan", "abc"), "--x-lim"),
    ("decide track.csv", TRACK, "--max-gap", ("0", "-1", "nan", "abc"), "--max-gap"),
    ("decide track.csv", TRACK, "--kb-exponent", ("nan", "inf", "abc"), "--kb-exponent"),
    ("decide track.csv", TRACK, "--fixed-s-lim", ("-1", "nan", "abc"), "--fixed-s-lim"),
    ("decide track.csv", TRACK, "--sqrt-kfrv0-min", ("-1", "nan", "abc"), "--sqrt-kfrv0-min"),
    ("decide track.csv", TRACK, "--plot", ("out.xyz", "out", "plot.gif"), "--plot"),
    # campaign
    ("campaign table1 --out c", {}, "--seed", SEED_BAD, "--seed"),
    ("campaign table1 --out c", {}, "--workers", INT_POS_BAD, "--workers"),
    ("campaign table1 --out c", {}, "--batch-size", INT_POS_BAD, "--batch-size"),
    ("campaign table1 --out c", {}, "--variant", ("bogus", ""), "--variant"),
    ("campaign table1 --out c", {}, "--turbulence", ("strong", ""), "--turbulence"),
    ("campaign table1 --out c", {}, "--pixelization", ("half",), "--pixelization"),
    ("campaign table1 --out c", {}, "--perception", ("lidar",), "--perception"),
    (
        "campaign table1 --out c",
        {},
        "--scheduler",
        ("http://x:1", "x:1", "tcp://", "tcp://h:notaport"),
        "scheduler",
    ),
    # simulate
    ("simulate", {}, "--speed", ("0", "-1", "nan", "inf", "abc", "1e9"), "--speed"),
    ("simulate", {}, "--cpa", ("-1", "nan", "inf", "abc"), "--cpa"),
    ("simulate", {}, "--beta", ("nan", "inf", "abc", "400"), "--beta"),
    ("simulate", {}, "--alpha", ("nan", "inf", "abc", "100"), "--alpha"),
    ("simulate", {}, "--tau", ("nan", "inf", "abc"), "--tau"),
    ("simulate", {}, "--intruder-size", ("0", "-1", "nan", "inf", "abc"), "--intruder-size"),
    ("simulate", {}, "--seed", SEED_BAD, "--seed"),
    ("simulate", {}, "--turbulence", ("strong",), "--turbulence"),
    ("simulate", {}, "--plot", ("out.xyz", "out"), "--plot"),
    # render
    ("render single --out r", {}, "--size", SIZE_BAD, "--size"),
    ("render single --out r", {}, "--frames", ("0", "-1", "abc", "2.5", "1000000000"), "--frames"),
    ("render single --out r", {}, "--seed", SEED_BAD, "--seed"),
    ("render single --out r", {}, "--format", ("gif", ""), "--format"),
    ("render paper15 --out r", {}, "--encounters", ("-1", "abc", "1000000000", "2.5"), "--encounters"),
    ("render paper15 --out r", {}, "--clutter", ("-1", "abc", "1000000"), "--clutter"),
    ("render paper15 --out r", {}, "--onset-fraction", PROB_BAD, "--onset-fraction"),
    # evaluate
    ("evaluate ds", DATASET, "--margin", ("-1", "nan", "inf", "abc"), "--margin"),
    ("evaluate ds", DATASET, "--polarity", ("up",), "--polarity"),
    ("evaluate ds", DATASET, "--sky", ("maybe",), "--sky"),
    ("evaluate ds", DATASET, "--sky-margin", INT_NONNEG_BAD, "--sky-margin"),
    ("evaluate ds", DATASET, "--border", INT_NONNEG_BAD, "--border"),
    ("evaluate ds", DATASET, "--evidence-border", INT_NONNEG_BAD, "--evidence-border"),
    ("evaluate ds", DATASET, "--p-enter", PROB_BAD, "--p-enter"),
    ("evaluate ds", DATASET, "--p-exit", PROB_BAD, "--p-exit"),
    ("evaluate ds", DATASET, "--scale", ("-1", "nan", "abc", "1e39"), "--scale"),
    ("evaluate ds", DATASET, "--p-stay", ("2", "abc"), "--p-stay"),
    ("evaluate ds", DATASET, "--se", ("rect:4", "blob"), "se"),
    ("evaluate ds", DATASET, "--rules", ("greedy9", "", ",,"), "rule"),
    ("evaluate ds", DATASET, "--figure-sequence", ("NOPE",), "--figure-sequence"),
    # demo
    ("demo --out d", {}, "--seed", SEED_BAD, "--seed"),
    ("demo --out d", {}, "--clouds", PROB_BAD, "--clouds"),
    ("demo --out d", {}, "--size", SIZE_BAD, "--size"),
    ("demo --out d", {}, "--focal-px", POS_BAD, "--focal-px"),
    ("demo --out d", {}, "--intruder-size", POS_BAD, "--intruder-size"),
    ("demo --out d", {}, "--intruder-speed", POS_BAD + ("1e9",), "--intruder-speed"),
    ("demo --out d", {}, "--cpa", ("-1", "nan", "inf", "abc"), "--cpa"),
    ("demo --out d", {}, "--t-before", POS_BAD + ("1e9",), "--t-before"),
    ("demo --out d", {}, "--frame-dt", ("0", "-1", "2", "nan", "abc"), "--frame-dt"),
    # bench
    ("bench detect", {}, "--sizes", ("100000x100000", "3x3", "abc", "0x10", "-5x5"), "--sizes"),
    ("bench detect", {}, "--budget", ("-1", "nan", "inf", "0", "abc"), "--budget"),
    ("bench campaign", {}, "--workers", ("0", "-1", "abc"), "--workers"),
    ("bench campaign", {}, "--repeat", ("0", "-1", "abc"), "--repeat"),
    ("bench campaign", {}, "--variant", ("bogus",), "--variant"),
]

ONE_OFF: list[Case] = [
    # the command line itself
    C("", "command is required"),
    C("frobnicate", "frobnicate"),
    C("--frobnicate", "--frobnicate"),
    C("detect", "INPUT"),
    C("detect frames --frobnicate", "--frobnicate", frames_D="frames"),
    C("bench", "bench is required"),
    C("bench frobnicate", "frobnicate"),
    C("campaign table1", "--out"),
    C("campaign table2 --out c", "table2"),
    C("render --out r", "WHAT"),
    C("render single", "--out"),
    C("decide", "track"),
    C("evaluate", "DATASET"),
    # detect: inputs
    C("detect nosuch.mkv", "nosuch.mkv"),
    C("detect empty.mkv", "empty.mkv", empty__mkv="empty"),
    C("detect text.mkv", "text.mkv", text__mkv="text"),
    C("detect bin.mkv", "bin.mkv", bin__mkv="binary"),
    C("detect cut.mkv", "cut.mkv", cut__mkv="truncated_mkv"),
    C("detect notes.txt", "notes.txt", notes__txt="text"),
    C("detect emptydir", "emptydir", emptydir_D="folder"),
    C("detect textdir", "textdir", textdir_D="folder_text_png"),
    C("detect mixed", "mixed", mixed_D="frames_mixed_sizes"),
    C("detect frames --mask nosuch.png", "--mask", frames_D="frames"),
    C("detect frames --mask notes.png", "--mask", frames_D="frames", notes__png="text"),
    C("detect frames --mask small.png", "mask", frames_D="frames", small__png="png_8x8"),
    C("detect frames --mask black.png", "mask", frames_D="frames", black__png="png_black"),
    C("detect frames --patch nosuch.json", "--patch", frames_D="frames"),
    C("detect frames --patch bin.json", "bin.json", frames_D="frames", bin__json="binary"),
    C("detect frames --patch p.json", "p.json", frames_D="frames", p__json="text"),
    C("detect frames --patch p.json", "p.json", frames_D="frames", p__json="json_number"),
    C("detect frames --patch p.json", "patch", frames_D="frames", p__json="json_patch_bad_sum"),
    C("detect frames --config nosuch.json", "nosuch.json", frames_D="frames"),
    C("detect frames --config bin.json", "bin.json", frames_D="frames", bin__json="binary"),
    C("detect frames --config c.json", "c.json", frames_D="frames", c__json="text"),
    C("detect frames --config c.json", "c.json", frames_D="frames", c__json="json_list"),
    C("detect frames --config c.json", "unknown field", frames_D="frames", c__json="json_unknown_field"),
    C("detect frames --config c.json", "scale", frames_D="frames", c__json="json_scale_overflow"),
    C("detect frames --config c.json", "greedy1", frames_D="frames", c__json="json_bad_threshold"),
    C("detect f32 --sky off", "f32", f32_D="frames_f32_extreme"),
    C("detect f32", "f32", f32_D="frames_f32_extreme"),
    # a NaN pixel in a frame the automatic sky mask samples: the folder and the frame are named
    C("detect nanf --stats s.csv", "nanf: frame 0", nanf_D="frames_f32_nan"),
    C("detect nanf --sky off --stats s.csv", "nanf: frame 0", nanf_D="frames_f32_nan"),
    C("detect f32 --profile paper --scale 1e-30", "f32", f32_D="frames_f32_extreme"),
    C("detect f32big --profile paper --scale 2", "scale", f32big_D="frames_f32_large"),
    C("detect frames --scale 2", "--scale", frames_D="frames"),  # the real profile has no scale
    C("detect frames --clutter-alpha 2", "--clutter-alpha", frames_D="frames"),
    C("detect frames --clutter-alpha x", "--clutter-alpha", frames_D="frames"),
    C("detect frames --confirm 4/3", "--confirm", frames_D="frames"),
    C("detect frames --confirm 3", "--confirm", frames_D="frames"),
    C("detect frames --confirm a/b", "--confirm", frames_D="frames"),
    C("detect frames --confirm greedy3=1/1", "--confirm", frames_D="frames"),
    C("detect frames --confirm isd=3/2", "--confirm", frames_D="frames"),
    C("detect frames --confirm isd=2/3,=1/1", "--confirm", frames_D="frames"),
    C("detect frames --scales 2,4", "--scales", frames_D="frames"),
    C("detect frames --scales 1,x", "--scales", frames_D="frames"),
    C("detect frames --scales 1,4,2", "--scales", frames_D="frames"),
    C("detect frames --scales 1,32", "--scales", frames_D="frames"),
    C("detect frames --profile fast", "--profile", frames_D="frames"),
    C("detect frames --motion ecc", "--motion", frames_D="frames"),
    C("detect frames --bank all", "--bank", frames_D="frames"),
    C("evaluate ds --scale 2", "--scale", ds_D="dataset"),
    C("evaluate ds --pool -1", "--pool", ds_D="dataset"),
    C("evaluate ds --confirm 0/3", "--confirm", ds_D="dataset"),
    C("evaluate ds --confirm baseline=2", "--confirm", ds_D="dataset"),
    C("evaluate ds --scales 1,1", "--scales", ds_D="dataset"),
    C("calibrate ds --far 1 --out t.json --scales 0,1", "--scales", ds_D="dataset"),
    C("evaluate ds --clutter-mode all", "--clutter-mode", ds_D="dataset"),
    C("evaluate ds --clutter-register 9", "--clutter-register", ds_D="dataset"),
    C("evaluate ds --clutter-register -1", "--clutter-register", ds_D="dataset"),
    C("evaluate ds --sky-ground dim", "--sky-ground", ds_D="dataset"),
    C("detect frames --sky-ground dim", "--sky-ground", frames_D="frames"),
    C("detect u16 --profile paper --scale 1e34 --sky off", "scale", u16_D="frames_u16"),
    # detect: outputs (nothing left behind, the message names the user's path)
    C("detect frames --stats afile/s.csv", "afile/s.csv", frames_D="frames", afile="text"),
    C("detect frames --stats adir", "adir", frames_D="frames", adir_D="folder"),
    C("detect frames --stats A.csv --detections afile/B.csv", "afile/B.csv", frames_D="frames", afile="text"),
    C("detect frames --stats A.csv --plot afile/p.png", "afile/p.png", frames_D="frames", afile="text"),
    C(
        "detect frames --stats A.csv --save-config afile/c.json",
        "afile/c.json",
        frames_D="frames",
        afile="text",
    ),
    C(
        "detect frames --stats new/A.csv --detections afile/B.csv",
        "afile/B.csv",
        frames_D="frames",
        afile="text",
    ),
    C("detect frames --stats " + "n" * 300 + ".csv", "n" * 20, frames_D="frames"),
    # thresholds
    C("thresholds --own-speed 23 17", "--own-speed"),
    C("thresholds --own-speed 0 17", "--own-speed"),
    C("thresholds --own-speed nan 17", "--own-speed"),
    C("thresholds --own-speed 17", "--own-speed"),
    C("thresholds --size-sweep 0 0 0", "--size-sweep"),
    C("thresholds --size-sweep 1 -1 2", "--size-sweep"),
    C("thresholds --size-sweep 5 1 2", "--size-sweep"),
    C("thresholds --size-sweep 0.5 1e-9 80", "--size-sweep"),
    C("thresholds --alpha-grid 0 0 10", "--alpha-grid"),
    C("thresholds --beta-grid 0 nan 10", "--beta-grid"),
    C("thresholds --kb-alpha-grid 0 1 1e9", "--kb-alpha-grid"),
    C("thresholds --kb-own-speeds 0", "--kb-own-speeds"),
    C("thresholds --kb-own-speeds nan", "--kb-own-speeds"),
    C("thresholds --out afile/t.txt", "afile/t.txt", afile="text"),
    C("thresholds --out adir", "adir", adir_D="folder"),
    # decide: inputs and outputs
    C("decide nosuch.csv", "nosuch.csv"),
    C("decide empty.csv", "empty.csv", empty__csv="empty"),
    C("decide bin.csv", "bin.csv", bin__csv="binary"),
    C("decide notes.csv", "notes.csv", notes__csv="text"),
    C("decide t.csv", "t.csv", t__csv="track_missing_column"),
    C("decide t.csv", "t.csv", t__csv="track_not_number"),
    C("decide t.csv", "t.csv", t__csv="track_header_only"),
    C("decide t.csv", "t.csv", t__csv="track_nan"),
    C("decide t.csv", "t.csv", t__csv="track_time_backwards"),
    C("decide adir", "adir", adir_D="folder"),
    C("decide track.csv --out afile/o.csv", "afile/o.csv", track__csv="track", afile="text"),
    C("decide track.csv --out A.csv --plot afile/B.png", "afile/B.png", track__csv="track", afile="text"),
    C("decide track.csv --out afile/A.csv --plot B.png", "afile/A.csv", track__csv="track", afile="text"),
    C("decide track.csv --out adir", "adir", track__csv="track", adir_D="folder"),
    C("decide track.csv --rule fixed", "x_lim", track__csv="track"),
    # campaign
    C("campaign table1 --out c --scheduler tcp://127.0.0.1:1", "127.0.0.1:1"),
    C("campaign table1 --out c --vision-config v.json", "--vision-config", v__json="json_object"),
    C("campaign table1 --out c --perception vision --vision-config nosuch.json", "nosuch.json"),
    C("campaign table1 --out c --perception vision --vision-config bin.json", "bin.json", bin__json="binary"),
    C("campaign table1 --out c --perception vision --vision-config v.json", "v.json", v__json="text"),
    C("campaign table1 --out c --perception vision --vision-config v.json", "v.json", v__json="json_list"),
    C("campaign table1 --out c --perception vision --variant rectangle", "--variant"),
    C("campaign table1 --out c --perception vision --both-equipped", "--both-equipped"),
    C("campaign table1 --out c --perception vision --avoidance swerve", "--avoidance"),
    C("campaign table1 --out c --perception vision --turbulence light", "--turbulence"),
    C("campaign table1 --out afile", "afile", afile="text"),
    C("campaign table1 --out c", "c/campaign.json", **{"c/campaign.json": "binary"}),
    C("campaign table1 --out c", "different campaign", **{"c/campaign.json": "json_object"}),
    C("campaign table1 --out c --perception vision", "c/campaign.json", **{"c/campaign.json": "text"}),
    C("campaign table1 --out afile/c", "afile", afile="text"),
    # simulate: files
    C("simulate nosuch.daa", "nosuch.daa"),
    C("simulate empty.daa", "empty.daa", empty__daa="empty"),
    C("simulate bin.daa", "bin.daa", bin__daa="binary"),
    C("simulate notes.daa", "notes.daa", notes__daa="text"),
    C("simulate three.daa", "three.daa", three__daa="daa_three_aircraft"),
    C("simulate fast.daa", "fast.daa", fast__daa="daa_fast"),
    C("simulate nan.daa", "nan.daa", nan__daa="daa_nan"),
    C("simulate adir", "adir", adir_D="folder"),
    C("simulate enc.daa --intruder-size 0", "--intruder-size", enc__daa="daa"),
    C("simulate --save-daa afile/s.daa", "afile/s.daa", afile="text"),
    C("simulate --save-daa A.daa --plot afile/p.png", "afile/p.png", afile="text"),
    C("simulate --plot adir", "--plot", adir_D="folder"),
    # render
    C("render nosuch.json --out r", "nosuch.json"),
    C("render bin.json --out r", "bin.json", bin__json="binary"),
    C("render notes.json --out r", "notes.json", notes__json="text"),
    C("render l.json --out r", "l.json", l__json="json_list"),
    C("render single --out afile", "afile", afile="text"),
    C("render single --out full", "full", full_D="folder_nonempty"),
    C("render paper15 --out full", "full", full_D="folder_nonempty"),
    C("render paper15 --out afile", "afile", afile="text"),
    # evaluate
    C("evaluate nosuch", "nosuch"),
    C("evaluate emptydir", "emptydir", emptydir_D="folder"),
    C("evaluate notes.txt", "notes.txt", notes__txt="text"),
    C("evaluate ds --mask nosuch.png", "nosuch.png", ds_D="dataset"),
    C("evaluate ds --mask notes.png", "notes.png", ds_D="dataset", notes__png="text"),
    C("evaluate ds --patch nosuch.json", "--patch", ds_D="dataset"),
    C("evaluate ds --patch bin.json", "bin.json", ds_D="dataset", bin__json="binary"),
    C("evaluate ds --border 2 --evidence-border 3", "evidence", ds_D="dataset"),
    C("evaluate far", "truth", far_D="dataset_truth_far"),
    C("evaluate bintruth", "truth.csv", bintruth_D="dataset_truth_binary"),
    C("evaluate badmeta", "meta.json", badmeta_D="dataset_meta_binary"),
    # valid inputs one by one whose combination has no solution: said so, with the derivation's reason
    C("thresholds --s-lim0-round 1", "no solution: s_lim0_round: S_LIM0"),
    C("thresholds --r-max 1000", "no solution: r_max: eq. (10)"),
    C("thresholds --own-speed 1 1000", "the threshold inputs have no solution"),
    # JSON inputs the parser cannot take (nested too deeply, an integer too long): one line naming the file
    C("evaluate badmeta", "meta.json", badmeta_D="dataset_meta_deep"),
    C("evaluate badmeta", "meta.json", badmeta_D="dataset_meta_huge_int"),
    # frame rates outside [0.001, 100000] frames/s: an integer float() cannot hold, 1e308 (an image of
    # impossible size downstream), 1e-300 (300-digit latencies); `detect` reads meta.json too
    C("evaluate badmeta", "'fps'", badmeta_D="dataset_meta_fps_huge_int"),
    C("evaluate badmeta", "'fps'", badmeta_D="dataset_meta_fps_1e308"),
    C("evaluate badmeta", "'fps'", badmeta_D="dataset_meta_fps_tiny"),
    C("detect frames --stats s.csv", "meta.json", frames_D="frames", **{"frames/meta.json": "json_fps_zero"}),
    C("detect frames --stats s.csv", "meta.json", frames_D="frames", **{"frames/meta.json": "json_fps_string"}),
    C("detect frames --stats s.csv", "meta.json", frames_D="frames", **{"frames/meta.json": "json_fps_huge_int"}),
    C("calibrate badmeta --far 1 --out t.json", "meta.json", badmeta_D="dataset_meta_deep"),
    C("detect frames --patch p.json", "p.json", frames_D="frames", p__json="json_deep"),
    C("detect frames --config c.json", "c.json", frames_D="frames", c__json="json_deep"),
    C("detect frames --config c.json", "c.json", frames_D="frames", c__json="json_huge_int"),
    # a bad value inside a config file names the file as well as the field
    C("detect frames --config c.json", "c.json: p_enter", frames_D="frames", c__json="json_config_p_enter_nan"),
    C("detect frames --config c.json", "c.json: mask", frames_D="frames", c__json="json_config_mask_string"),
    C("detect frames --config c.json", "c.json: clutter_alpha", frames_D="frames", c__json="json_config_alpha_tiny"),
    C("detect frames --clutter-alpha 1e-320", "--clutter-alpha", frames_D="frames"),
    C("evaluate ds --clutter-alpha 0", "--clutter-alpha", ds_D="dataset"),
    C("detect frames --defect-frames 1", "--defect-frames", frames_D="frames"),
    C("detect frames --defect-frames x", "--defect-frames", frames_D="frames"),
    C("evaluate ds --defect-frames 256", "--defect-frames", ds_D="dataset"),
    C("calibrate ds --far 1 --out t.json --defect-frames 1.5", "--defect-frames", ds_D="dataset"),
    C("detect frames --pole-length 2", "--pole-length", frames_D="frames"),
    C("detect frames --pole-length x", "--pole-length", frames_D="frames"),
    C("detect frames --pole-length 1e9", "--pole-length", frames_D="frames"),
    C("evaluate ds --pole-length 1002", "--pole-length", ds_D="dataset"),
    C("evaluate ds --pole-length nan", "--pole-length", ds_D="dataset"),
    C("calibrate ds --far 1 --out t.json --pole-length 7.5", "--pole-length", ds_D="dataset"),
    C("detect frames --noise-gate 0", "--noise-gate", frames_D="frames"),
    C("detect frames --noise-gate inf", "--noise-gate", frames_D="frames"),
    C("detect frames --noise-scales 1,x", "--noise-scales", frames_D="frames"),
    C("evaluate ds --noise-gate -2", "--noise-gate", ds_D="dataset"),
    C("evaluate ds --noise-scales 4,1", "--noise-scales", ds_D="dataset"),
    C("calibrate ds --far 1 --out t.json --noise-gate nan", "--noise-gate", ds_D="dataset"),
    C("calibrate ds --far 1 --out t.json --noise-scales 1,32", "--noise-scales", ds_D="dataset"),
    # an option of the real profile with the paper profile is refused, not silently ignored
    C("detect frames --profile paper --noise-gate 3", "--noise-gate", frames_D="frames"),
    C("detect frames --profile paper --scales 1,4", "--scales", frames_D="frames"),
    C("evaluate ds --profile paper --pole-length 20", "--pole-length", ds_D="dataset"),
    C("evaluate ds --profile paper --confirm 2/3", "--confirm", ds_D="dataset"),
    C("calibrate ds --far 1 --out t.json --profile paper --motion off", "--motion", ds_D="dataset"),
    C("detect frames --stats s.csv", "meta.json", frames_D="frames", **{"frames/meta.json": "json_deep"}),
    C("evaluate ds --thresholds t.json", "t.json", ds_D="dataset", t__json="json_deep"),
    C("render d.json --out r", "d.json", d__json="json_deep"),
    C("campaign table1 --out c --perception vision --vision-config v.json", "v.json", v__json="json_deep"),
    C("campaign table1 --out c", "c/campaign.json", **{"c/campaign.json": "json_deep"}),
    C("watch 0 --camera c.json", "c.json", c__json="json_deep"),
    C("watch 0 --camera c.json", "c.json", c__json="json_huge_int"),
    C("watch 0 --config c.json", "c.json", c__json="json_deep"),
    C("watch 0 --decision d.json", "d.json", d__json="json_deep"),
    C("watch 0 --intruder-size nan", "--intruder-size"),
    C("watch 0 --system-id 256", "--system-id"),
    # a FIFO (or socket, device) as an input blocked the read until a writer came: a hang
    C("evaluate ds", "truth.csv", ds_D="dataset_truth_fifo"),
    C("evaluate ds", "meta.json", ds_D="dataset_meta_fifo"),
    C("decide f.csv", "f.csv", f__csv="fifo"),
    C("simulate f.daa", "f.daa", f__daa="fifo"),
    C("detect frames --config f.json", "f.json", frames_D="frames", f__json="fifo"),
    C("watch 0 --camera f.json", "f.json", f__json="fifo"),
    # an empty option value: `--out ''` wrote into the current folder, others were silently ignored
    C("demo --out ''", "--out"),
    C("campaign table1 --out ''", "--out"),
    C("evaluate ds --out ''", "--out", ds_D="dataset"),
    C("detect frames --record ''", "--record", frames_D="frames"),
    C("detect frames --aot ''", "--aot", frames_D="frames"),
    C("detect frames --aot-rule ''", "--aot-rule", frames_D="frames"),
    C("watch 0 --events ''", "--events"),
    # optics for which seed 001's thresholds have no solution, said before any work with the option
    C("demo --out d --focal-px 10", "--focal-px: no decision thresholds"),
    C("demo --out d --focal-px 1e-320", "--focal-px"),
    C("decide track.csv --s-lim0 0", "--s-lim0", track__csv="track"),
    C("decide track.csv --rule fixed --x-lim 0", "--x-lim", track__csv="track"),
    C("simulate f.daa", "f.daa: line 4: sy = 1e+300 is beyond", f__daa="daa_far"),
    C("simulate f.daa", "f.daa: states", f__daa="daa_still"),
    C("sim-vehicle enc.daa --mavlink udpout:127.0.0.1:14550 --seed -1", "--seed", enc__daa="daa"),
    C("sim-vehicle enc.daa --mavlink udpout:127.0.0.1:14550 --summary afile/s.json", "--summary: afile/s.json",
      enc__daa="daa", afile="text"),
    C("simulate --speed 1e-320", "--speed"),
    C("render single --out r --size 65x49 --format mkv --frames 3", "even frame sizes"),
    # refused before the first frame (it failed at frame 961, the first whose drift left the canvas)
    C("render long.json --out r", "long.json: n_frames", long__json="render_config_long"),
    C("render single --out r --frames 2000", "n_frames"),
    C("evaluate ds --review-worst -1", "--review-worst", ds_D="dataset"),
    C("evaluate ds --late -1", "--late", ds_D="dataset"),
    C("evaluate ds --late nan", "--late", ds_D="dataset"),
    C("evaluate ds --late inf", "--late", ds_D="dataset"),
    C("evaluate ds --border 0", "--evidence-border", ds_D="dataset"),
    # frames the detector cannot take name their source
    C("detect tiny --stats s.csv", "tiny", tiny_D="frames_tiny"),
    C("evaluate ds", "seq01", ds_D="dataset_tiny"),
    C("evaluate ds", "seq01", ds_D="dataset_mixed_depth"),
    C("detect frames --record r", "r: unsupported video suffix", frames_D="frames"),
    C("calibrate ds --far 1 --out t.json --folds 99999999999999999999999999", "--folds", ds_D="dataset"),
    C("calibrate ds --far 1 --out t.json --folds 1", "--folds", ds_D="dataset"),
    C("calibrate ds --far 1 --out t.json --seed -1", "--seed", ds_D="dataset"),
    C("watch 0 --system-id 0", "--system-id"),
    C("watch 0 --system-id -5", "--system-id"),
    C("watch 0 --component-id 99999999999", "--component-id"),
    C("watch 0 --intruder-size inf", "--intruder-size"),
    C("evaluate ds --out afile", "afile", ds_D="dataset", afile="text"),
    # demo
    C("demo --out afile", "afile", afile="text"),
    C("demo --out afile/d", "afile", afile="text"),
    # interrupted (Ctrl-C) or a full disk in the middle: outputs already staged must not appear
    *[
        C(cmd, "interrupted" if how == "interrupt" else expect, inject=f"{where}={how}", **files)
        for cmd, where, expect, files in [
            (
                "detect frames --stats A.csv --detections B.csv --plot p.png --save-config c.json",
                "skysentry.detect.cli:plot_statistics",
                "--plot: p.png",
                FRAMES_KW,
            ),
            (
                "detect frames --stats new/A.csv --plot new/p.png",
                "matplotlib.figure:Figure.savefig",
                "--plot: new/p.png",
                FRAMES_KW,
            ),
            (
                "decide track.csv --out A.csv --plot B.png",
                "matplotlib.figure:Figure.savefig",
                "B.png",
                TRACK_KW,
            ),
            ("simulate --save-daa A.daa --plot p.png", "matplotlib.figure:Figure.savefig", "p.png", {}),
            ("evaluate ds --out res", "matplotlib.figure:Figure.savefig", "res/", DATASET_KW),
            (
                "render paper15 --out set --encounters 2 --clutter 1 --frames 2 --size 64x48",
                "json:dump",
                "set/paper15.json",
                {},
            ),
            ("demo --out d --size 160x120 --no-video --t-before 2", "csv:writer", "d/stats.csv", {}),
        ]
        for how in ("interrupt", "enospc")
    ],
    C(
        "demo --out d --size 160x120 --no-video --t-before 2",
        "interrupted",
        inject="skysentry.report:write_encounter_report=interrupt",
    ),
    C(
        "campaign table1 --out c --workers 1",
        "interrupted",
        inject="skysentry.sim.campaign:_run_local=interrupt",
    ),
    # bench
    C("bench detect --json afile/b.json --sizes 8x8 --budget 0.01", "afile/b.json", afile="text"),
    C("bench campaign --workers", "--workers"),
]


def cases() -> list[Case]:
    rows: list[Case] = []
    for prefix, files, opt, values, expect in VALUE_FAMILIES:
        for v in values:
            argv = (
                *shlex.split(prefix),
                f"{opt}={v}" if v.startswith("-") or v == "" else opt,
                *(() if v.startswith("-") or v == "" else (v,)),
            )
            rows.append(Case(argv, dict(files), expect))
    rows.extend(ONE_OFF)
    return rows
