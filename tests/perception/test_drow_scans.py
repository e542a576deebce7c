"""DROW v2 scan files (``<seq>.csv``) and the detector's score on them, from simulated stand-ins."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from decision.cli import main
from decision.pipeline import average_precision, evaluate_drow
from estimation.errors import DataFormatError
from perception.pipeline import LaserDetector
from perception.scan import NoiseModel, ScannerModel
from perception.simulation import Simulation, load_scenario
from perception.simulation.drow import (
    DROW_ANGLE_INCREMENT,
    DROW_ANGLE_MIN,
    DROW_N_BEAMS,
    DROW_RANGE_MAX,
    read_drow_scans,
)

# DROW's loader: phi = linspace(-fov / 2, fov / 2, 450), fov = 449 x 0.5 deg.
PHI = np.linspace(-np.deg2rad(224.5) / 2, np.deg2rad(224.5) / 2, 450)


def test_geometry_is_drows() -> None:
    np.testing.assert_allclose(DROW_ANGLE_MIN + DROW_ANGLE_INCREMENT * np.arange(DROW_N_BEAMS), PHI, atol=1e-12)


def _write_sequence(folder: Path, seed: int = 3, every: int = 2) -> tuple[Path, list, list]:
    """A simulated ward corridor seen by a scanner of DROW's geometry, written as DROW files:
    ``run.csv`` (every scan) and ``run.wc`` (every ``every``-th scan: the chairs with 3+ returns)."""
    drow = ScannerModel("drow", DROW_ANGLE_MIN, DROW_ANGLE_INCREMENT, DROW_N_BEAMS, 0.05, DROW_RANGE_MAX, 12.5,
                        noise=NoiseModel(sigma=0.03, resolution=0.01))
    frames = Simulation(load_scenario("ward_corridor"), scanner=drow, rng=seed).run(duration=4.0)
    lines, labels, truth = [], [], []
    for k, f in enumerate(frames):
        lines.append(",".join([str(1000 + k), repr(f.stamp)] + [repr(float(r)) for r in f.scan.ranges]))
        if k % every:
            continue
        counts = f.returns_per_object()
        chairs = [o for o in f.objects if o.cls == "wheelchair" and o.id < counts.size and counts[o.id] >= 3]
        xy = f.to_sensor(np.array([[o.x, o.y] for o in chairs]).reshape(-1, 2))
        rphi = [[float(np.hypot(*p)), float(np.arctan2(p[1], p[0]))] for p in xy]
        labels.append(f"{1000 + k},{json.dumps(rphi)}")
        truth.append((f, xy))
    (folder / "run.csv").write_text("\n".join(lines) + "\n")
    (folder / "run.wc").write_text("\n".join(labels) + "\n")
    return folder / "run.csv", frames, truth


def test_scans_read_back_exactly(tmp_path: Path) -> None:
    path, frames, _ = _write_sequence(tmp_path)
    seqs, scans = read_drow_scans(path)
    assert seqs.tolist() == [1000 + k for k in range(len(frames))]
    for s, f in zip(scans, frames, strict=True):
        np.testing.assert_array_equal(s.ranges, f.scan.ranges)
        assert s.stamp == f.stamp and s.angle_min == DROW_ANGLE_MIN and s.n_beams == 450


def test_evaluate_drow_counts_as_an_independent_matching(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path, _, truth = _write_sequence(tmp_path)
    det = LaserDetector.default("wheelchair")
    tp = fp = fn = 0
    for f, xy in truth:  # Hungarian matching within 0.5 m, written out here
        found = np.array([d.position for d in det.detect(f.scan)]).reshape(-1, 2)
        d = np.hypot(*(found[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)) if len(found) and len(xy) else None
        m = 0
        if d is not None:
            rows, cols = linear_sum_assignment(np.where(d <= 0.5, d, 1e6))
            m = int((d[rows, cols] <= 0.5).sum())
        tp, fp, fn = tp + m, fp + len(found) - m, fn + len(xy) - m
    assert tp > 0
    out = evaluate_drow([tmp_path], progress=False)
    assert f"1 sequences, {len(truth)} labelled scans" in out and f"(TP {tp}, FP {fp}, FN {fn})" in out
    assert main(["evaluate", "--quiet", "--drow", str(path)]) == 0
    assert f"(TP {tp}, FP {fp}, FN {fn})" in capsys.readouterr().out


@pytest.mark.parametrize("line, match", [
    ("1,0.5," + ",".join(["1.0"] * 449), "450 ranges, got 451"),
    ("1,0.5,a" + ",1.0" * 449, "expected numbers"),
    ("nan,0.5" + ",1.0" * 450, "expected seq"),
])
def test_bad_scan_lines(tmp_path: Path, line: str, match: str) -> None:
    p = tmp_path / "bad.csv"
    p.write_text(line + "\n")
    with pytest.raises(DataFormatError, match=match):
        read_drow_scans(p)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="cannot read"):
        read_drow_scans(tmp_path / "missing.csv")
    (tmp_path / "empty.csv").write_text("\n")
    with pytest.raises(DataFormatError, match="no scan lines"):
        read_drow_scans(tmp_path / "empty.csv")
    (tmp_path / "x.csv").write_text("1,0.5" + ",1.0" * 450 + "\n")
    with pytest.raises(DataFormatError, match="no wheelchair labels x.wc"):
        evaluate_drow([tmp_path / "x.csv"], progress=False)
    with pytest.raises(DataFormatError, match="neither"):
        evaluate_drow([tmp_path / "nope.txt"], progress=False)
    assert main(["evaluate", "--drow", str(tmp_path / "nope.txt")]) == 2


def test_average_precision_by_hand() -> None:
    # Frame A: labels (1, 0), (3, 0); detections (1.1, 0) 0.9 hit, (5, 0) 0.8 miss, (3.2, 0) 0.3 hit.
    # Frame B: label (2, 0); detection (2, 0.1) 0.6 hit. In score order: hit, false, hit, hit of 3
    # labels: P = 1, 1/2, 2/3, 3/4 at R = 1/3, 1/3, 2/3, 1, so AP = (1 + 2/3 + 3/4) / 3.
    frames = [([0.9, 0.8, 0.3], [[1.1, 0.0], [5.0, 0.0], [3.2, 0.0]], [[1.0, 0.0], [3.0, 0.0]]),
              ([0.6], [[2.0, 0.1]], [[2.0, 0.0]])]
    assert average_precision(frames, 0.5) == pytest.approx((1 + 2 / 3 + 3 / 4) / 3)
    # every label matched: scikit-learn's average precision of the hits agrees
    from sklearn.metrics import average_precision_score

    assert average_precision(frames, 0.5) == pytest.approx(average_precision_score([1, 0, 1, 1], [0.9, 0.8, 0.6, 0.3]))
    # a label nobody finds caps the recall at 3/4; two detections of one label: the higher hits
    assert average_precision(frames + [([], np.zeros((0, 2)), [[9.0, 9.0]])], 0.5) == pytest.approx(
        (1 + 2 / 3 + 3 / 4) / 4)
    assert average_precision([([0.5, 0.9], [[0.0, 0.1], [0.0, -0.1]], [[0.0, 0.0]])], 0.5) == pytest.approx(1.0)
    assert average_precision([([0.9], [[0.0, 0.0]], np.zeros((0, 2)))], 0.5) == 0.0


def test_average_precision_takes_tied_scores_as_one_threshold() -> None:
    # Two detections of score 0.5, one hit of two labels: one point of the curve, P = 1/2 at
    # R = 1/2, AP = 1/4 whatever their order (the hit first gave 1/2 before).
    from sklearn.metrics import average_precision_score

    lab = np.array([[0.0, 0.0], [10.0, 10.0]])
    for order in ([[0.0, 0.0], [5.0, 5.0]], [[5.0, 5.0], [0.0, 0.0]]):
        assert average_precision([(np.array([0.5, 0.5]), np.array(order), lab)], 0.5) == pytest.approx(0.25)
    assert 0.5 * average_precision_score([1, 0], [0.5, 0.5]) == pytest.approx(0.25)
    # random tied scores, every label found: scikit-learn's rule exactly
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(2, 12))
        hit = rng.random(n) < 0.6
        score = np.round(rng.random(n), 1)
        xy = np.where(hit[:, None], np.c_[np.arange(n), np.zeros(n)], np.c_[np.arange(n), np.full(n, 50.0)])
        labels = np.c_[np.arange(n), np.zeros(n)][hit]
        if hit.any():
            got = average_precision([(score, xy, labels)], 0.5)
            assert got == pytest.approx(average_precision_score(hit, score), abs=1e-12)


def test_evaluate_drow_says_what_it_cannot_score(tmp_path: Path) -> None:
    from estimation.errors import ValidationError

    path, _, _ = _write_sequence(tmp_path, every=4)
    wc = path.with_suffix(".wc")
    good = wc.read_text()
    # labels of frames the .csv does not hold: counted, not dropped silently
    wc.write_text(good + "99998,[]\n99999,[[2.0,0.1]]\n")
    out = evaluate_drow([path], progress=False)
    assert "(2 labelled frames without a scan skipped)" in out
    # nothing matches: an error, not precision 0.000 / recall 0.000
    wc.write_text("99999,[[2.0,0.1]]\n")
    with pytest.raises(DataFormatError, match="none of the 1 labelled frames has a scan"):
        evaluate_drow([path], progress=False)
    # a frame labelled twice, a seq twice in the scans
    first = good.splitlines()[0]
    wc.write_text(first + "\n" + first + "\n")
    with pytest.raises(DataFormatError, match="labelled twice"):
        evaluate_drow([path], progress=False)
    wc.write_text(good)
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines + [lines[0]]) + "\n")
    with pytest.raises(DataFormatError, match="appears more than once"):
        evaluate_drow([path], progress=False)
    path.write_text("\n".join(lines) + "\n")
    # the same file twice is one sequence
    assert evaluate_drow([path, tmp_path], progress=False).startswith("DROW, 1 sequences")
    for kw in ({"max_range": -1.0}, {"max_range": float("nan")}, {"radius": -1.0}):
        with pytest.raises(ValidationError, match="expected a finite distance > 0 m"):
            evaluate_drow([path], progress=False, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("line", ["10,[2.0,0.1]", "10,[[2.0,0.1,3.0,0.2]]", "10,[[-2.0,0.1]]", "10,[[true,false]]"])
def test_label_lines_of_another_structure_are_refused(tmp_path: Path, line: str) -> None:
    # a flat pair was one label, a row of four two labels, a negative range a mirrored label,
    # and true / false (1, 0)
    from perception.simulation.drow import read_drow_labels

    p = tmp_path / "x.wc"
    p.write_text(line + "\n")
    with pytest.raises(DataFormatError, match="x.wc:1"):
        read_drow_labels(p)
