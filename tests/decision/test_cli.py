"""The command line: --help everywhere, one-line errors with a non-zero exit, no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from decision.cli import build_parser, main
from estimation.errors import DataFormatError, ValidationError

ROOT = Path(__file__).resolve().parents[2]
SUBCOMMANDS = ["demo", "simulate", "train", "evaluate", "track", "score", "freespace"]


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "decision.cli", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)


@pytest.mark.parametrize("sub", SUBCOMMANDS)
def test_every_subcommand_has_help(sub, capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([sub, "--help"])
    assert exc.value.code == 0
    assert sub in capsys.readouterr().out


def test_bad_flag_is_one_line_and_nonzero():
    r = run_cli("demo", "--no-such-flag")
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0, r.stderr
    assert "--no-such-flag" in r.stderr and "Traceback" not in r.stderr


def test_missing_bag_is_one_line_and_nonzero(tmp_path):
    r = run_cli("track", str(tmp_path / "missing.bag"), "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0, r.stderr
    assert "missing.bag" in r.stderr and "Traceback" not in r.stderr


def test_missing_images_are_one_line_and_nonzero(tmp_path):
    r = run_cli("freespace", str(tmp_path / "l.png"), str(tmp_path / "r.png"))
    assert r.returncode == 2
    assert "l.png" in r.stderr and "Traceback" not in r.stderr


def test_no_subcommand_is_an_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main([])
    assert exc.value.code == 2


@pytest.mark.parametrize("sub", ["simulate", "evaluate"])
def test_unknown_scanner_preset_is_one_line_and_nonzero(sub, tmp_path, capsys):
    args = [sub, str(tmp_path / "x.bag")] if sub == "simulate" else [sub]
    assert main([*args, "--scanner", "lms999", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scanner: 'lms999'" in err[0] and "s300" in err[0]
    assert not (tmp_path / "x.bag").exists()


@pytest.mark.parametrize(("flags", "expected", "bags", "skip"), [
    ([], False, (), False), (["--real-negatives"], True, (), False),
    (["--negatives", "a.bag", "b.mcap"], False, ["a.bag", "b.mcap"], False),
    (["--negatives", "a.bag", "--skip-invalid"], False, ["a.bag"], True),
])
def test_train_passes_the_negatives_flags(flags, expected, bags, skip, tmp_path, monkeypatch, capsys):
    import perception.classifiers.train as train

    seen = {}

    def fake(out, seed, progress, real_negatives, negative_bags, skip_invalid):
        seen.update(out=out, seed=seed, real_negatives=real_negatives, negative_bags=negative_bags,
                    skip_invalid=skip_invalid)
        return {"n_training_clusters": 0}

    monkeypatch.setattr(train, "train_default_models", fake)
    assert main(["train", "--out", str(tmp_path / "m"), "--seed", "3", "--quiet", *flags]) == 0
    assert seen == {"out": tmp_path / "m", "seed": 3, "real_negatives": expected, "negative_bags": bags,
                    "skip_invalid": skip}
    assert "n_training_clusters: 0" in capsys.readouterr().out


def test_evaluate_wheelchair_free_counts_every_detection(tmp_path, capsys):
    # room_a holds wheelchairs, so there is something to count: the function does not look at
    # labels, it takes every detection on the recording for a false one.
    from decision.pipeline import evaluate_false_alarms
    from perception.io import read_scans, write_simulation
    from perception.pipeline import LaserDetector
    from perception.simulation import Simulation, load_scenario

    bag = tmp_path / "free.bag"
    write_simulation(bag, Simulation(load_scenario("room_a"), rng=3).run(duration=2.0))
    det = LaserDetector.default("wheelchair")
    per_scan = [len(det.detect(s)) for s in read_scans(bag, "/scan")]
    assert sum(per_scan) > 0
    # the simulated bag keeps its chairs in /ground_truth/wheelchair: counted, and said so
    with pytest.warns(UserWarning, match="ground_truth/wheelchair"):
        (row,) = evaluate_false_alarms([bag], progress=False)
    assert (row["topic"], row["scans"], row["false_detections"], row["scans_with_one"]) == (
        "/scan", len(per_scan), sum(per_scan), sum(1 for n in per_scan if n))
    near = [sum(1 for d in det.detect(s) if np.hypot(*d.position) <= 2.0) for s in read_scans(bag, "/scan")]
    with pytest.warns(UserWarning, match="ground_truth/wheelchair"):
        assert evaluate_false_alarms([bag], max_range=2.0, progress=False)[0]["false_detections"] == sum(near)
    assert main(["evaluate", "--wheelchair-free", str(bag), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert f"{sum(per_scan)} false wheelchair detections in {len(per_scan)} scans" in out
    assert main(["evaluate", "--wheelchair-free", str(tmp_path / "none.bag"), "--quiet"]) == 2
    assert "none.bag" in capsys.readouterr().err
    with pytest.raises(DataFormatError, match="/front"), pytest.warns(UserWarning, match="ground_truth"):
        evaluate_false_alarms([bag], topics=["/front"], progress=False)
    with pytest.raises(ValidationError, match="max_range"):
        evaluate_false_alarms([bag], max_range=0.0, progress=False)


@pytest.mark.parametrize(("args", "flag"), [
    (["freespace", "l.png", "r.png", "--camera-height", "-1"], "--camera-height"),
    (["freespace", "l.png", "r.png", "--camera-height", "0"], "--camera-height"),
    (["freespace", "l.png", "r.png", "--focal", "0"], "--focal"),
    (["freespace", "l.png", "r.png", "--baseline", "nan"], "--baseline"),
    (["track", "x.bag", "--report-window", "nan"], "--report-window"),
    (["score", "t.jsonl", "x.bag", "--radius", "-1"], "--radius"),
    (["score", "t.jsonl", "x.bag", "--radius", "0"], "--radius"),
    (["score", "t.jsonl", "x.bag", "--radius", "nan"], "--radius"),
    (["score", "t.jsonl", "x.bag", "--threshold", "0"], "--threshold"),
])
def test_bad_numeric_flags_name_the_flag(args, flag, capsys):
    # Checked while parsing, before any file is opened (none of these exist).
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"argument {flag}: expected" in err[0], err


def test_camera_height_is_checked_by_the_library_too(tmp_path):
    from decision.freespace import freespace_from_files

    with pytest.raises(ValidationError, match="camera_height"):
        freespace_from_files(ROOT / "docs" / "img" / "missing.png", tmp_path / "r.png", camera_height_m=-1.0)


def test_out_that_is_a_file_is_one_line(tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("x")
    assert main(["demo", "--out", str(taken), "--quiet", "--no-animation", "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "existing file" in err[0] and str(taken) in err[0]
    assert main(["track", str(tmp_path / "x.bag"), "--out", str(taken), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "existing file" in err[0]


def test_non_utf8_drow_file_is_a_data_format_error(tmp_path, capsys):
    from perception.simulation.drow import read_drow_labels, read_drow_scans

    bad = tmp_path / "seq.csv"
    bad.write_bytes(b"0,0.0," + b"1.0," * 449 + b"1.0\n\xff\xfe\x00x\n")
    with pytest.raises(DataFormatError, match=r"seq\.csv:2: expected DROW scans as UTF-8"):
        read_drow_scans(bad)
    labels = tmp_path / "seq.wc"
    labels.write_bytes(b"\xff\n")
    with pytest.raises(DataFormatError, match=r"seq\.wc:1: expected DROW labels as UTF-8"):
        read_drow_labels(labels)
    assert main(["evaluate", "--drow", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "seq." in err[0] and "UTF-8" in err[0]


def test_simulate_runs_a_scenario_file_for_its_own_duration(tmp_path, capsys):
    # A room of one's own: a 2 s scenario with one still chair 3 m ahead, facing the sensor.
    from perception.io import read_pose_arrays, read_scans

    sc = tmp_path / "mine.yaml"
    sc.write_text(
        "name: mine\nduration: 2.0\nscanner: lms200\nsensor: {pose: [0.0, 0.0, 0.0]}\n"
        "walls:\n  - points: [[-1, -4], [6, -4], [6, 4], [-1, 4], [-1, -4]]\n"
        "objects:\n  - {cls: wheelchair, id: 7, pose: [3.0, 0.0, 3.14159]}\n")
    bag = tmp_path / "mine.bag"
    assert main(["simulate", str(bag), "--scenario", str(sc), "--quiet"]) == 0
    scans = read_scans(bag)
    assert len(scans) == 18  # 2 s at the LMS200's 9 Hz: the scenario's duration, not 20 s
    truth = read_pose_arrays(bag, "/ground_truth/wheelchair")
    assert np.allclose(truth[0][1][0, :2], [3.0, 0.0])
    # a missing file is one line and exit 2, naming it
    assert main(["simulate", str(bag), "--scenario", str(tmp_path / "none.yaml"), "--quiet"]) == 2
    assert "cannot read scenario file" in capsys.readouterr().err


@pytest.mark.parametrize("sub", ["demo", "simulate", "evaluate", "train"])
def test_a_negative_seed_is_an_argparse_error(sub, tmp_path, capsys):
    # numpy's SeedSequence raised "expected non-negative integer" with a traceback, after the
    # command had started
    args = [sub, str(tmp_path / "x.bag")] if sub == "simulate" else [sub]
    with pytest.raises(SystemExit) as exc:
        main([*args, "--seed", "-1"])
    assert exc.value.code == 2
    assert "argument --seed: expected a seed, an integer >= 0, got '-1'" in capsys.readouterr().err


def test_a_reader_that_closes_early_gets_no_traceback(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    # `wheelsense score ... | head -1`: a command's print to a pipe whose reader is gone raises
    # BrokenPipeError, which came out as a traceback and exit status 1. main turns it into the
    # shell's quiet 141 and points stdout at /dev/null for the final flush.
    import decision.cli as cli

    def command(argv: object) -> int:
        raise BrokenPipeError(32, "Broken pipe")

    with open(tmp_path / "stdout", "w") as out:
        monkeypatch.setattr(cli, "_main", command)
        monkeypatch.setattr(sys, "stdout", out)
        assert cli.main(["score", "a", "b"]) == 141


def test_evaluate_refuses_two_sources(capsys: pytest.CaptureFixture[str]) -> None:
    # given --drow and --wheelchair-free, evaluate ignored --drow, even a missing file
    assert main(["evaluate", "--drow", "missing.csv", "--wheelchair-free", "missing.bag", "--quiet"]) == 2
    assert "expected one source to evaluate on, got both" in capsys.readouterr().err


def test_report_window_inf_means_every_confirmed_track(monkeypatch: pytest.MonkeyPatch) -> None:
    # --report-window inf passed the parser and then failed as "report_window: expected finite
    # seconds", naming the Python argument; tracks updated within any time are every confirmed one
    import decision.pipeline as pipeline

    seen: dict[str, object] = {}
    monkeypatch.setattr(pipeline, "track_bag", lambda *a, **k: seen.update(k) or "ok")
    for value, expected in (("inf", None), ("-1", None), ("0.5", 0.5)):
        assert main(["track", "x.bag", "--report-window", value, "--quiet"]) == 0
        assert seen["report_window"] == expected
