"""Review of round ten's own diff (d17ad21..): findings with independent expected values, and
controls that pass before and after the fixes."""

from __future__ import annotations

import pytest


@pytest.mark.parametrize("source", ["--wheelchair-free", "--drow"])
def test_evaluate_refuses_a_seed_it_would_ignore(source: str, capsys: pytest.CaptureFixture[str]) -> None:
    """Commit 70782d8 refuses --scenario and --scanner with --wheelchair-free / --drow because
    "they set a simulated run and were ignored without a word"; --seed sets the same simulated
    run (it is passed only to evaluate_detector) and was still ignored without a word:
    ``evaluate --drow X --seed 5`` evaluated the recordings and exited 0 as if the seed meant
    something. Expected (the commit's own rule, by reading _cmd_evaluate): exit 2, one line
    naming --seed and the source, before any file is read (the path here does not exist)."""
    from decision.cli import main

    assert main(["evaluate", source, "missing.bag", "--seed", "5", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--seed" in err and source in err and "missing.bag" not in err, err


def test_evaluate_simulated_run_keeps_seed_one_by_default_control() -> None:
    """Control: a simulated evaluation without --seed still runs seed 1 (the documented default
    of the parser before the fix), and a given seed reaches it."""
    from decision.cli import build_parser

    p = build_parser()
    assert p.parse_args(["evaluate", "--seed", "7"]).seed == 7
    from decision import cli

    seen: dict[str, object] = {}

    def fake(**kw: object) -> str:
        seen.update(kw)
        return "ok"

    import decision.pipeline as dp

    old = dp.evaluate_detector
    dp.evaluate_detector = fake  # type: ignore[assignment]
    try:
        assert cli.main(["evaluate", "--quiet"]) == 0
    finally:
        dp.evaluate_detector = old  # type: ignore[assignment]
    assert seen["seed"] == 1 and seen["scenario"] == "hospital_corridor"


class _Started(Exception):
    """The simulation started: the output was not checked first."""


def test_simulate_refuses_a_bag_in_a_missing_folder_before_simulating(monkeypatch: pytest.MonkeyPatch,
                                                                     tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Commits a9a3445 / e7dd4dd: "an output that cannot be written is refused before the work"
    (simulate OUT.bag). probe_writable probes the *nearest existing* folder, so for
    ``simulate newdir/run.bag`` it probed the current folder and passed, the whole scenario was
    simulated, and rosbags' Writer (which opens the file with mode 'xb' and makes no folders)
    failed with a bare ``FileNotFoundError: [Errno 2] No such file or directory:
    'newdir/run.bag'`` naming no field (checked by hand: 0.3 s of simulation, then that
    error). Expected: a ValidationError naming ``out`` and the missing folder, before
    Simulation.run."""
    from decision.pipeline import simulate_to_bag
    from estimation.errors import ValidationError
    from perception.simulation import Simulation

    def started(*_: object, **__: object) -> None:
        raise _Started("the simulation ran before the bag's folder was checked")

    monkeypatch.setattr(Simulation, "run", started)
    with pytest.raises(ValidationError, match="out: .*newdir.*does not exist"):
        simulate_to_bag(tmp_path / "newdir" / "run.bag", scenario="room_a", duration=1.0, progress=False)


def test_a_bag_in_an_existing_folder_or_the_current_one_is_still_taken_control(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Control: check_new_bag takes a new bag in an existing folder, a relative name in the
    current folder, and a folder reached through a symlink; probe_writable leaves nothing there."""
    from perception.io import check_new_bag, probe_writable

    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    monkeypatch.chdir(tmp_path)
    for p in ("run.bag", tmp_path / "real" / "run.bag", "link/run.bag"):
        probe_writable(check_new_bag(p), "out", folder=False)
    probe_writable("not/yet/there", "out_dir")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["link", "real"]
    assert list((tmp_path / "real").iterdir()) == []


def test_float32_models_are_renormalised_and_float64_keeps_its_tolerance_control() -> None:
    """Control for 6b15163: a float32 ``[[0.9, 0.2], [0.1, 0.8]]`` is taken and renormalised in
    float64 (hand: (0.5, 0.5) predicts to (0.55, 0.45)); a float64 column off by 2e-8 is still
    refused (the float64 tolerance is 1e-9 per entry, 2e-9 here); a numpy-int identity is exact."""
    from fractions import Fraction

    import numpy as np

    from estimation.beliefs import Categorical
    from estimation.discrete import DiscreteBayesFilter, MarkovTransition
    from estimation.errors import NotStochasticError

    t = MarkovTransition(np.array([[0.9, 0.2], [0.1, 0.8]], dtype=np.float32))
    p = DiscreteBayesFilter(Categorical([0.5, 0.5]), t).predict().probs
    np.testing.assert_allclose(p, [0.55, 0.45], rtol=1e-7)
    with pytest.raises(NotStochasticError):
        MarkovTransition(np.array([[0.9, 0.2], [0.1 - 2e-8, 0.8]]))
    q = DiscreteBayesFilter(Categorical([Fraction(1, 3), Fraction(2, 3)]),
                            MarkovTransition(np.eye(2, dtype=np.int64))).predict().probs
    assert list(q) == [Fraction(1, 3), Fraction(2, 3)]


@pytest.mark.parametrize("below", ["", "sub"])
def test_probe_writable_refuses_a_folder_through_a_broken_link(tmp_path, below: str) -> None:  # type: ignore[no-untyped-def]
    """probe_writable skips the parts of the path that do not exist and probes the nearest
    existing folder. A broken symbolic link does not "exist" (Path.exists follows it), so for
    ``train --out models`` with ``models`` a dangling link the probe passed on the folder above
    and the models' own ``mkdir(parents=True, exist_ok=True)`` failed only after training (13
    minutes), with a bare FileExistsError. The oracle is the OS itself: that mkdir raises here.
    Expected: a ValidationError naming the field and the link, at the probe."""
    from estimation.errors import ValidationError
    from perception.io import probe_writable

    link = tmp_path / "models"
    link.symlink_to(tmp_path / "gone")
    out = link / below if below else link
    with pytest.raises(FileExistsError):
        out.mkdir(parents=True, exist_ok=True)  # what the save does after the work
    with pytest.raises(ValidationError, match="out_dir: .*models.*broken"):
        probe_writable(out, "out_dir")
    with pytest.raises(ValidationError, match="out: "):
        probe_writable(link / "run.bag", "out", folder=False)


def test_evaluate_passes_an_empty_scenario_on_instead_of_the_default(monkeypatch: pytest.MonkeyPatch) -> None:
    """70782d8 made --scenario default None and passed ``args.scenario or "hospital_corridor"``:
    ``--scenario ""`` (an unset shell variable, ``--scenario "$SCEN"``) then evaluated the
    hospital corridor without a word, where before it reached evaluate_detector and was refused
    ("scenario: '' is not one of [...]"). Expected: the given value passed on as it is."""
    import decision.pipeline as dp
    from decision import cli

    seen: dict[str, object] = {}
    monkeypatch.setattr(dp, "evaluate_detector", lambda **kw: seen.update(kw) or "ok")
    assert cli.main(["evaluate", "--scenario", "", "--quiet"]) == 0
    assert seen["scenario"] == ""
