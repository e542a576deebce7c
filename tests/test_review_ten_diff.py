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
