"""Review round ten, as a new user with the README, the docs and the CLI: failing tests for what
a user met.

Expected values come from the documents' own words (getting_started.md, demo.md: "Errors a user
can cause ... print one line and exit with status 2"; the code's own "before minutes of
training" checks) or from the operating system, never from the library's output."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from estimation.errors import ValidationError

# A place no process can write into, root included: mkdir in /proc fails (ENOENT) whatever the
# permissions say. Linux only; the permission-based twin below needs a user other than root.
UNWRITABLE = Path("/proc/wheelsense_review_ten/out")
needs_proc = pytest.mark.skipif(not sys.platform.startswith("linux") or not Path("/proc").is_dir(),
                                reason="needs Linux's /proc as a folder nothing can be written into")


class _Started(Exception):
    """Raised by a stand-in for the long work: reaching it means the output was not checked first."""


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from perception.io import write_simulation
    from perception.simulation import Simulation, load_scenario

    bag = tmp_path_factory.mktemp("bag") / "room.bag"
    write_simulation(bag, Simulation(load_scenario("room_a"), rng=3).run(duration=1.0))
    return bag


def _refuse_work(monkeypatch: pytest.MonkeyPatch, module: str, name: str) -> None:
    import importlib

    def started(*_: object, **__: object) -> None:
        raise _Started(f"{module}.{name} ran before the output was checked")

    monkeypatch.setattr(importlib.import_module(module), name, started)


@needs_proc
def test_train_refuses_an_unwritable_out_dir_before_training(monkeypatch: pytest.MonkeyPatch) -> None:
    """``wheelsense train --out /proc/x`` trained for about 13 minutes (the CLI's help) and only
    then failed to save, with an OSError naming no flag. train_default_models checks a file in
    the way "before minutes of training"; a folder it cannot write into must be refused the same
    way: a ValidationError naming ``out_dir`` before the segmenter is tuned (its first stage)."""
    from perception.classifiers import train

    _refuse_work(monkeypatch, "perception.classifiers.train", "tuned_segmenter")
    with pytest.raises(ValidationError, match="out_dir"):
        train.train_default_models(UNWRITABLE, progress=False)


def test_train_refuses_a_read_only_out_dir_before_training(monkeypatch: pytest.MonkeyPatch,
                                                           tmp_path: Path) -> None:
    """The same with a folder without write permission (``chmod 500``), the common case off
    root: refused before the segmenter is tuned, naming ``out_dir``."""
    from perception.classifiers import train

    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as root: permissions do not stop writes")
        _refuse_work(monkeypatch, "perception.classifiers.train", "tuned_segmenter")
        with pytest.raises(ValidationError, match="out_dir"):
            train.train_default_models(locked / "models", progress=False)
    finally:
        locked.chmod(0o700)


@needs_proc
def test_track_bag_refuses_an_unwritable_out_dir_before_reading_the_bag(monkeypatch: pytest.MonkeyPatch,
                                                                         small_bag: Path) -> None:
    """``wheelsense track BAG --out /proc/x`` detected and tracked the whole bag (8 s for the
    leg_tracker demo bag; minutes for a long recording) and then failed with ``[Errno 2] No such
    file or directory: '/proc/x'``, naming no flag. track_bag checks its out_dir "before the
    (long) read of the bag": an unwritable one must fail there, a ValidationError naming
    ``out_dir``, before any scan is read."""
    from decision.pipeline import track_bag

    _refuse_work(monkeypatch, "perception.io", "iter_scans")
    with pytest.raises(ValidationError, match="out_dir"):
        track_bag(small_bag, out_dir=UNWRITABLE, animation=False, progress=False)


@needs_proc
def test_simulate_refuses_an_unwritable_bag_path_before_simulating(monkeypatch: pytest.MonkeyPatch) -> None:
    """``wheelsense simulate /proc/x.bag`` simulated the whole scenario (60 s of the hospital
    corridor by default) before failing to write; the bag's folder must be checked first."""
    from decision.pipeline import simulate_to_bag
    from perception.simulation import Simulation

    def started(*_: object, **__: object) -> None:
        raise _Started("the simulation ran before the output was checked")

    monkeypatch.setattr(Simulation, "run", started)
    with pytest.raises(ValidationError, match="out"):
        simulate_to_bag(UNWRITABLE.parent / "run.bag", scenario="room_a", duration=1.0, progress=False)


@needs_proc
def test_cli_track_unwritable_out_is_one_line_naming_the_field(small_bag: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    """The CLI's contract (getting_started.md, "The command line"): one line on stderr, status 2,
    and (demo.md) the error names what was wrong: here ``out_dir``."""
    from decision.cli import main

    assert main(["track", str(small_bag), "--out", str(UNWRITABLE), "--no-animation", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "out_dir" in err, err


def test_control_track_bag_into_a_new_nested_folder_leaves_no_probe_behind(small_bag: Path,
                                                                           tmp_path: Path) -> None:
    """Control (passes before and after): a writable output folder that does not exist yet is
    created, the track file written, and nothing else is left in it or in its parent."""
    from decision.pipeline import track_bag

    out = tmp_path / "a" / "b"
    track_bag(small_bag, out_dir=out, target="wheelchair", animation=False, progress=False)
    assert sorted(p.name for p in out.iterdir()) == ["tracks.jsonl", "tracks.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]


def test_api_reference_holds_no_absolute_path_of_one_checkout() -> None:
    """docs/api.md showed ``MODELS_DIR`` as ``PosixPath('/work/main/perception/models')`` and
    ``DATA_DIR`` as ``PosixPath('/work/shared/data')``: regenerating it (tools/gen_api.py) in any
    other checkout gave a diff, and a reader saw a path of the authors' machine. Both are
    defined relative to the package (``Path(__file__).parents``), so the reference should say so."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "api.md").read_text()
    assert "PosixPath('/" not in text and "WindowsPath(" not in text


@pytest.mark.parametrize("target", ["person", "chair", "Wheelchair"])
def test_default_detector_of_an_unknown_target_names_the_targets(target: str) -> None:
    """README: "``wheelsense track`` defaults to people"; a user who then asks for
    ``LaserDetector.default("person")`` got ``ModelFormatError: path: no pipeline file
    .../perception/models/person_pipeline.json``, which reads as a broken install. The
    docstring's targets are {"wheelchair", "leg"} (the files in perception/models): the error
    should be a ValidationError naming ``target`` and the targets that exist."""
    from perception.pipeline import LaserDetector

    with pytest.raises(ValidationError, match=r"target.*'leg'.*'wheelchair'"):
        LaserDetector.default(target)


def test_control_default_detectors_of_the_shipped_targets_load() -> None:
    """Control: the two shipped targets load, each with its own target name."""
    from perception.pipeline import LaserDetector

    assert LaserDetector.default().target == "wheelchair"
    assert LaserDetector.default("leg").target == "leg"


def test_wheelchair_free_evaluation_says_when_the_bags_truth_holds_wheelchairs(small_bag: Path) -> None:
    """``wheelsense evaluate --wheelchair-free run.bag`` on the bag of ``wheelsense simulate``
    printed "144 false wheelchair detections in 90 scans" and nothing else: every detection
    counted as false, though the bag's own /ground_truth/wheelchair holds the chairs it saw (a
    silent wrong result: most of those detections are right). The docs' rule, "every detection
    on them is false", holds for recordings *without* a wheelchair. The function does not read
    labels (tests/decision/test_cli.py counts on it), so it goes on, but it must say so: a
    UserWarning naming the field and the truth topic."""
    from decision.pipeline import evaluate_false_alarms
    from perception.io import read_pose_arrays

    assert sum(len(p) for _, p in read_pose_arrays(small_bag, "/ground_truth/wheelchair")) > 0  # the premise
    with pytest.warns(UserWarning, match="bags.*/ground_truth/wheelchair"):
        evaluate_false_alarms([small_bag], progress=False)


def test_training_negatives_say_when_the_bags_truth_holds_wheelchairs(monkeypatch: pytest.MonkeyPatch,
                                                                      small_bag: Path, tmp_path: Path) -> None:
    """``wheelsense train --negatives run.bag`` took every cluster of a simulated run, its
    wheelchairs included, for a negative, without a word: the detector learns to miss chairs.
    The same warning, before the (13-minute) training starts."""
    from perception.classifiers import train

    _refuse_work(monkeypatch, "perception.classifiers.train", "tuned_segmenter")
    with pytest.warns(UserWarning, match="negative_bags.*/ground_truth/wheelchair"), pytest.raises(_Started):
        train.train_default_models(tmp_path / "m", negative_bags=[small_bag], progress=False)


def test_control_a_real_wheelchair_free_bag_is_scored_without_a_warning() -> None:
    """Control: leg_tracker's positive_2 bag (people only, no wheelchair truth topic) is scored,
    83 scans (positive_2's /training_scan messages), and nothing is said."""
    from decision.pipeline import evaluate_false_alarms
    from perception.classifiers.train import DATA_DIR

    bag = DATA_DIR / "leg_tracker" / "training_scans" / "positive_2_extracted.bag"
    if not bag.exists():
        pytest.skip(f"no leg_tracker data at {bag}")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        (row,) = evaluate_false_alarms([bag], progress=False)
    assert row["scans"] == 83


@pytest.mark.parametrize(("argv", "field", "expected"), [
    (["track", "run.bag", "--report-window", "-inf"], "report_window", -float("inf")),
    (["freespace", "l.png", "r.png", "--doffs", "-1.2e2"], "doffs", -120.0),
    (["freespace", "l.png", "r.png", "--cx", "-3E1"], "cx", -30.0),
])
def test_cli_takes_negative_numbers_in_float_notation(argv: list[str], field: str, expected: float) -> None:
    """``wheelsense track --help``: "--report-window ... (default 1; negative or inf: every
    confirmed track)". ``-inf`` is both, and float() reads it, but the command answered
    "argument --report-window: expected one argument": argparse takes only ``-12`` and ``-1.5``
    for negative numbers and read ``-inf``, ``-1.2e2`` as flags. Expected: the values float()
    gives (``float('-1.2e2') == -120.0``)."""
    from decision.cli import build_parser

    assert getattr(build_parser().parse_args(argv), field) == expected


def test_control_cli_negative_integers_and_a_real_flag_after_a_value() -> None:
    """Control: ``-1`` parsed before and after; an option after a value is still an option."""
    from decision.cli import build_parser

    args = build_parser().parse_args(["track", "run.bag", "--report-window", "-1", "--target", "wheelchair"])
    assert (args.report_window, args.target) == (-1.0, "wheelchair")


@pytest.mark.parametrize("name", ["existing.bag", "run.BAG", "run"])
def test_simulate_refuses_a_bag_name_it_cannot_write_before_simulating(monkeypatch: pytest.MonkeyPatch,
                                                                        tmp_path: Path, name: str) -> None:
    """``wheelsense simulate run.bag`` over an existing run.bag simulated the default scenario
    (60 s of corridor; 12 s on the shared machine) and then said "path: run.bag exists already";
    a name not ending in .bag the same. write_simulation's own checks, which need no
    simulation, must come first."""
    from decision.pipeline import simulate_to_bag
    from perception.simulation import Simulation

    (tmp_path / "existing.bag").write_bytes(b"")

    def started(*_: object, **__: object) -> None:
        raise _Started("the simulation ran before the bag's name was checked")

    monkeypatch.setattr(Simulation, "run", started)
    with pytest.raises(ValidationError, match="path"):
        simulate_to_bag(tmp_path / name, scenario="room_a", duration=1.0, progress=False)


def test_track_bag_loads_the_models_before_reading_the_bag(monkeypatch: pytest.MonkeyPatch, small_bag: Path,
                                                           tmp_path: Path) -> None:
    """``wheelsense track BAG --models DIR`` with a DIR that holds no models read the whole bag
    (and its poses) before saying "no pipeline file DIR/leg_pipeline.json": minutes for a long
    recording. Loading the models needs nothing from the bag; it must fail first."""
    from decision.pipeline import track_bag
    from estimation.errors import ModelFormatError

    _refuse_work(monkeypatch, "perception.io", "iter_scans")
    with pytest.raises(ModelFormatError, match="pipeline"):
        track_bag(small_bag, out_dir=tmp_path / "out", models=tmp_path / "no_models", animation=False,
                  progress=False)


def test_cli_prints_a_warning_as_one_line(small_bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The CLI's errors are one line ("wheelsense score: error: ..."); its warnings came in
    Python's format, ``/.../decision/cli.py:148: UserWarning: ...`` and then the CLI's own
    source line (``r = score_bag(Path(args.tracks), ...``), which tells a user nothing. Expected:
    one line, ``wheelsense evaluate: warning: <message>``, and the command's status 0."""
    from decision.cli import main

    assert main(["evaluate", "--wheelchair-free", str(small_bag), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("wheelsense evaluate: warning: bags:") and err.count("\n") == 1, err
    assert ".py:" not in err


@pytest.mark.parametrize("extra", [["--scanner", "s300"], ["--scenario", "room_a"]])
@pytest.mark.parametrize("source", ["--wheelchair-free", "--drow"])
def test_evaluate_refuses_simulation_settings_it_would_ignore(extra: list[str], source: str,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    """evaluate --wheelchair-free / --drow read recordings; --scanner and --scenario set a simulated
    run and were ignored without a word (found by the reviewer, fixed after the review): one line
    naming the flag, exit 2, before any bag is read (the bag named here does not exist)."""
    from decision.cli import main

    assert main(["evaluate", source, "missing.bag", *extra, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert extra[0] in err and source in err and "missing.bag" not in err
