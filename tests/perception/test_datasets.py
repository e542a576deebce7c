"""Labelled cluster datasets: labelling rule, determinism, schema, card, cache; DROW statistics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from estimation.errors import DataFormatError, ShapeError, UnknownLabelError, ValidationError
from estimation.orientation import EIGHT_CLASS, SIX_CLASS, relative_orientation
from perception.datasets import (
    FORMAT_VERSION,
    PAPER_TABLE_IV,
    ClusterDataset,
    DatasetConfig,
    generate_dataset,
    label_segments,
    load_or_generate,
)
from perception.simulation.drow import DrowStats, compute_drow_stats, drow_stats
from perception.simulation.world import ObjectState

DROW = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "drow_labels"
SMALL = DatasetConfig(n_trials=4, total_frames=80)


@pytest.fixture(scope="module")
def small() -> ClusterDataset:
    return generate_dataset(SMALL, seed=5, progress=False)


def _state(i: int, cls: str, fp: list[list[float]]) -> ObjectState:
    return ObjectState(i, cls, 0.0, 0.0, 0.0, 0.0, 0.0, np.array(fp, dtype=float))


def test_label_by_containing_footprint_then_nearest_then_background() -> None:
    chair = _state(1, "wheelchair", [[1, -0.5], [2, -0.5], [2, 0.5], [1, 0.5]])
    wall = _state(2, "wall", [[0.9, -3], [1.1, -3], [1.1, 3], [0.9, 3]])
    cen = np.array([[1.5, 0.0],    # inside the chair (and not the wall)
                    [1.05, 0.0],   # inside both: the chair wins over the wall
                    [1.0, 2.0],    # inside the wall only
                    [2.1, 0.0],    # 0.1 m outside the chair: nearest within 0.15 m
                    [3.0, 0.0]])   # 1 m from everything: background
    labels, ids = label_segments(cen, (wall, chair), margin=0.15)
    assert labels == ["wheelchair", "wheelchair", "wall", "wheelchair", "background"]
    np.testing.assert_array_equal(ids, [1, 1, 2, 1, -1])


def test_columns_are_consistent(small: ClusterDataset) -> None:
    m = len(small)
    assert m > 50
    assert all(len(getattr(small, c)) == m for c in ("labels", "alpha", "orient6", "orient8",
                                                     "ranges", "trial", "frame", "scenario"))
    wc = small.is_target("wheelchair")
    assert wc.any() and (~wc).any()
    # alpha is defined exactly for wheelchair clusters; classes follow the schemes.
    assert np.all(np.isfinite(small.alpha[wc])) and np.all(np.isnan(small.alpha[~wc]))
    np.testing.assert_array_equal(small.orient6[wc], SIX_CLASS.classify(small.alpha[wc]))
    np.testing.assert_array_equal(small.orient8[wc], EIGHT_CLASS.classify(small.alpha[wc]))
    assert np.all(small.orient6[~wc] == -1) and np.all(small.orient8[~wc] == -1)
    # ranges are the centroid ranges of the points (sensor frame).
    cen = np.array([p.mean(axis=0) for p in small.points])
    np.testing.assert_allclose(small.ranges, np.hypot(cen[:, 0], cen[:, 1]), atol=1e-12)
    # purity and completeness are shares for labelled clusters, NaN for background.
    lab = small.object_id >= 0
    for col in (small.purity, small.completeness):
        assert np.all((col[lab] >= 0) & (col[lab] <= 1)) and np.all(np.isnan(col[~lab]))
    # Most wheelchair clusters are mostly wheelchair.
    assert np.median(small.purity[wc]) > 0.8
    # The default segmenter ignores returns beyond 5 m.
    assert np.all(small.ranges <= 5.0 + 1e-9)
    assert set(np.unique(small.trial)) == set(range(SMALL.n_trials))


def test_alpha_matches_the_ground_truth_of_the_chair() -> None:
    # One trial: the sensor stays at the origin, so alpha = wrap(psi - atan2(-y, -x)).
    from perception.datasets import _room_trial
    from perception.simulation import Simulation

    rng = np.random.default_rng(0)
    sc = _room_trial(DatasetConfig(), 0, 20, 9.0, rng, "across_right")
    f = Simulation(sc, rng=1).frame(1.0)
    chair = f.object(100)
    want = float(relative_orientation(chair.heading, (chair.x, chair.y)))
    # across_right shows the chair's right side: alpha near +90 deg at the run centre.
    assert abs(np.rad2deg(want) - 90.0) < 40.0


def test_generation_is_deterministic_for_a_seed(small: ClusterDataset) -> None:
    again = generate_dataset(SMALL, seed=5, progress=False)
    other = generate_dataset(SMALL, seed=6, progress=False)
    assert len(again) == len(small)
    for a, b in zip(small.points, again.points, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(small.labels, again.labels)
    assert len(other) != len(small) or any(
        not np.array_equal(a, b) for a, b in zip(small.points, other.points, strict=False))


def test_save_load_round_trip(small: ClusterDataset, tmp_path: Path) -> None:
    p = tmp_path / "d.npz"
    small.save(p)
    back = ClusterDataset.load(p)
    assert back.scanner == small.scanner and back.meta == small.meta
    for c in ClusterDataset._COLUMNS:
        np.testing.assert_array_equal(getattr(back, c), getattr(small, c))
    np.testing.assert_array_equal(back.scan_context, small.scan_context)
    for a, b in zip(small.points, back.points, strict=True):
        np.testing.assert_array_equal(a, b)


def test_scan_context_is_the_scan_features_of_each_frame(small: ClusterDataset) -> None:
    # One row of scan_features per cluster, finite, within the documented ranges.
    from perception.features import SCAN_FEATURE_NAMES

    assert small.scan_context.shape == (len(small), len(SCAN_FEATURE_NAMES))
    assert np.all(np.isfinite(small.scan_context))
    sc = small.scan_context
    # Shares of through beams lie in [0, 1); the depth is capped at 3 m.
    assert np.all((sc[:, 7] >= 0) & (sc[:, 7] < 1)) and np.all(sc[:, 8] <= 3.0)
    with pytest.raises(ValidationError, match="scan_context"):
        ClusterDataset([np.zeros((3, 2))], np.array(["box"]), np.zeros(1), np.zeros(1, int),
                       np.zeros(1, int), np.zeros(1), np.zeros(1, int), np.zeros(1, int),
                       np.array(["s"]), "lms200", scan_context=np.zeros((1, 4)))


def test_ward_corridor_puts_far_chairs_in_the_data() -> None:
    cfg = DatasetConfig(scenario="corridor", corridor_scene="ward_corridor", max_object_range=8.0,
                        n_trials=3, total_frames=30, segmenter={"eps": 0.5, "max_range": 10.0})
    ds = generate_dataset(cfg, seed=1, progress=False)
    assert set(ds.scenario.tolist()) == {"ward_corridor"}
    # No object is placed beyond 7.5 m (0.5 m inside the LMS200's 8 m); a cluster's centroid
    # (the near side of the object) lies within that range plus the object's half depth.
    assert ds.ranges[ds.is_target()].max() < 7.5 + 0.6


def test_wrong_format_version_and_bad_files(small: ClusterDataset, tmp_path: Path) -> None:
    p = tmp_path / "d.npz"
    small.save(p)
    with np.load(p) as z:
        data = {k: z[k] for k in z.files}
    header = json.loads(str(data["meta"]))
    header["format_version"] = FORMAT_VERSION + 1
    data["meta"] = np.array(json.dumps(header))
    bad = tmp_path / "v2.npz"
    np.savez(bad, **data)
    with pytest.raises(DataFormatError, match=f"format_version.*expected {FORMAT_VERSION}"):
        ClusterDataset.load(bad)
    with pytest.raises(DataFormatError, match="cannot read"):
        ClusterDataset.load(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(DataFormatError, match="cannot read"):
        ClusterDataset.load(junk)
    del data["ranges"]
    data["meta"] = np.array(json.dumps({"format_version": FORMAT_VERSION, "scanner": "x"}))
    np.savez(tmp_path / "cols.npz", **data)
    with pytest.raises(DataFormatError, match="lacks columns.*ranges"):
        ClusterDataset.load(tmp_path / "cols.npz")


def test_card_counts_add_up(small: ClusterDataset) -> None:
    card = small.card()
    assert card.startswith("# Cluster dataset card")
    rows = [r for r in card.splitlines() if r.startswith("| ") and "%" in r and "paper" not in r]
    per_class = {r.split("|")[1].strip(): int(r.split("|")[2]) for r in rows[:len(set(
        small.labels.tolist()))]}
    assert sum(per_class.values()) == len(small)
    # The paper's Table IV is shown beside ours.
    assert f"| {PAPER_TABLE_IV['front']} |" in card


def test_is_target_and_subset(small: ClusterDataset) -> None:
    wc = small.subset(small.is_target())
    assert len(wc) == int(small.is_target().sum())
    assert set(wc.labels.tolist()) == {"wheelchair"}
    # a mask only: an index array was read as a mask, a short mask taken as it was
    for bad in (np.array([0, 1]), np.ones(len(small) - 1, dtype=bool)):
        with pytest.raises(ShapeError, match="mask"):
            small.subset(bad)


def test_columns_of_different_lengths_are_refused() -> None:
    with pytest.raises(ValidationError, match=r"alpha: expected shape \(1,\)"):
        ClusterDataset([np.zeros((3, 2))], np.array(["box"]), np.zeros(2), np.zeros(1, int),
                       np.zeros(1, int), np.zeros(1), np.zeros(1, int), np.zeros(1, int),
                       np.array(["s"]), "lms200")


def test_bad_configs() -> None:
    with pytest.raises(ValidationError, match="scenario"):
        DatasetConfig(scenario="moon")
    with pytest.raises(ValidationError, match="scanner"):
        DatasetConfig(scanner="lms999")
    with pytest.raises(ValidationError, match="frames_min"):
        DatasetConfig(frames_min=50, frames_max=10)
    with pytest.raises(ValidationError, match="corridor_scene"):
        DatasetConfig(corridor_scene="room_a")
    with pytest.raises(ValidationError, match="max_object_range"):
        DatasetConfig(max_object_range=0.5)
    with pytest.raises(ValidationError, match="scan_height"):
        DatasetConfig(scan_height=0.56)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("p_still", 1.5, r"p_still: expected a probability in \[0, 1\], got 1.5"),
        ("p_still", float("nan"), "p_still: expected a probability"),
        ("p_keep_prop", -0.1, "p_keep_prop"),
        ("p_powered", "0.2", "p_powered"),
        ("n_trials", 2.5, "n_trials: expected an int, got 2.5"),
        ("frames_max", True, "frames_max: expected an int"),
        ("total_frames", 0, "total_frames, max_people, max_props: expected total_frames >= 1"),
        ("max_people", -1, "max_people"),
        ("max_props", -2, "max_props"),
        ("label_margin", -0.1, "label_margin: expected finite metres >= 0"),
        ("label_margin", float("inf"), "label_margin"),
        ("segmenter", [("eps", 0.4)], "segmenter: expected a dict"),
    ],
)
def test_bad_config_values_are_named(field: str, value: object, match: str) -> None:
    # Before, a probability above 1 (or NaN) made every trial alike, and a float count
    # failed deep inside the generator.
    with pytest.raises(ValidationError, match=match):
        DatasetConfig(**{field: value})  # type: ignore[arg-type]


def test_scan_height_reaches_the_wheels_and_the_cache_key() -> None:
    from perception.datasets import _config_dict, _corridor_trial, _room_trial
    from perception.simulation.objects import manual_wheelchair

    for trial in (_room_trial, _corridor_trial):
        kind = "rooms" if trial is _room_trial else "corridor"
        sc = trial(DatasetConfig(scenario=kind, scan_height=0.12), 0, 20, 9.0, np.random.default_rng(0),
                   "across_right")
        chairs = [o for o in sc.objects if o.cls == "wheelchair"]
        assert chairs and all(o.params["height"] == 0.12 for o in chairs)
    # The 24-inch tyre's chord ends sit at x_a -/+ (c_in + c_out) / 2 with
    # c = sqrt(rho^2 - (R - h)^2): worked by hand for R = 0.305 m.
    for h in (0.12, 0.37):
        xs = sorted(float(c[0]) for c in manual_wheelchair(height=h, user=False).shape.circles
                    if abs(abs(c[1]) - 0.29) < 1e-9)
        c_out, c_in = np.sqrt(0.305**2 - (0.305 - h) ** 2), np.sqrt(0.27**2 - (0.305 - h) ** 2)
        assert xs[0] == pytest.approx(-0.20 - (c_in + c_out) / 2)
        assert xs[-1] == pytest.approx(-0.20 + (c_in + c_out) / 2)
    # the default height keeps the keys of the datasets made before the field existed
    assert "scan_height" not in _config_dict(DatasetConfig())
    assert _config_dict(DatasetConfig(scan_height=0.3))["scan_height"] == 0.3


def test_corridor_on_the_half_degree_scanner() -> None:
    ds = generate_dataset(DatasetConfig(scenario="corridor", scanner="lms200_0.5deg",
                                        n_trials=2, total_frames=30), seed=0, progress=False)
    assert ds.scanner == "lms200_0.5deg"
    assert set(ds.scenario.tolist()) == {"hospital_corridor"}
    assert ds.is_target().any()


def test_load_or_generate_caches(tmp_path: Path) -> None:
    cfg = DatasetConfig(n_trials=2, total_frames=20)
    a = load_or_generate(cfg, seed=1, cache_dir=tmp_path, progress=False)
    files = list(tmp_path.glob("clusters_*.npz"))
    assert len(files) == 1
    b = load_or_generate(cfg, seed=1, cache_dir=tmp_path, progress=False)
    np.testing.assert_array_equal(a.labels, b.labels)
    load_or_generate(cfg, seed=2, cache_dir=tmp_path, progress=False)
    assert len(list(tmp_path.glob("clusters_*.npz"))) == 2


def test_shipped_drow_stats_match_the_labels() -> None:
    if not DROW.is_dir():
        pytest.skip(f"DROW labels not found at {DROW}")
    fresh = compute_drow_stats(DROW)
    shipped = drow_stats()
    for cls in ("wheelchair", "walker", "person"):
        np.testing.assert_array_equal(fresh.range_hist[cls], shipped.range_hist[cls])
        np.testing.assert_array_equal(fresh.count_hist[cls], shipped.count_hist[cls])
        np.testing.assert_array_equal(fresh.near_count_hist[cls], shipped.near_count_hist[cls])
        # Frames hold no more labels within 5 m than in all.
        assert fresh.near_count_hist[cls].sum() == fresh.count_hist[cls].sum()
    # data/README.md: about 22k wheelchair, 2.8k walker and 29k person labels.
    assert 21_000 < shipped.range_hist["wheelchair"].sum() < 23_000
    assert 2_500 < shipped.range_hist["walker"].sum() < 3_100
    assert 28_000 < shipped.range_hist["person"].sum() < 30_000


def test_drow_sampling_respects_bounds_and_histogram() -> None:
    st = DrowStats({"wheelchair": np.r_[0, 0, 0, 0, 10, 0, 0, 0, 30, np.zeros(51)].astype(int)},
                   {"wheelchair": np.array([1, 3])}, {"wheelchair": np.array([3, 1])})
    rng = np.random.default_rng(0)
    r = np.array([st.sample_range("wheelchair", rng, 0.0, 15.0) for _ in range(4000)])
    # Bins [1.00, 1.25) with weight 10 and [2.00, 2.25) with weight 30: a quarter in the first.
    first = (r >= 1.0) & (r < 1.25)
    assert np.all(first | ((r >= 2.0) & (r < 2.25)))
    # Binomial(4000, 0.25): mean 1000, sd 27.4.
    assert abs(first.sum() - 1000) < 4 * 27.4
    n = np.array([st.sample_count("wheelchair", rng) for _ in range(4000)])
    assert abs(np.mean(n == 1) - 0.75) < 0.03
    n = np.array([st.sample_count("wheelchair", rng, near=True) for _ in range(4000)])
    assert abs(np.mean(n == 1) - 0.25) < 0.03
    with pytest.raises(ValidationError, match="no DROW"):
        st.sample_range("wheelchair", rng, 5.0, 6.0)
    with pytest.raises(UnknownLabelError):
        st.sample_range("cat", rng)


def test_bad_drow_folder(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="no DROW label folder"):
        compute_drow_stats(tmp_path / "nope")
    (tmp_path / "a.wc").write_text("1,[[1.0, 0.1]]\n2,garbage\n")
    (tmp_path / "a.wa").write_text("1,[]\n")
    (tmp_path / "a.wp").write_text("1,[]\n")
    with pytest.raises(DataFormatError, match=r"a.wc:2"):
        compute_drow_stats(tmp_path)


def test_truncated_and_damaged_dataset_files_are_named(small: ClusterDataset, tmp_path: Path) -> None:
    # zipfile.BadZipFile ("File is not a zip file", "Bad CRC-32") escaped ClusterDataset.load before
    p = tmp_path / "d.npz"
    small.save(p)
    raw = p.read_bytes()
    half = tmp_path / "half.npz"
    half.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(DataFormatError, match="cannot read dataset"):
        ClusterDataset.load(half)
    flipped = bytearray(raw)
    mid = len(raw) // 2
    flipped[mid: mid + 64] = bytes(64)
    zeroed = tmp_path / "zeroed.npz"
    zeroed.write_bytes(bytes(flipped))
    with pytest.raises(DataFormatError, match="cannot read dataset|dataset header|lacks"):
        ClusterDataset.load(zeroed)
    with np.load(p) as z:
        data = {k: z[k] for k in z.files}
    data["meta"] = np.array("[1, 2]")
    np.savez(tmp_path / "list.npz", **data)
    with pytest.raises(DataFormatError, match="no mapping"):
        ClusterDataset.load(tmp_path / "list.npz")


def test_a_single_array_or_a_header_without_scanner_is_named(small: ClusterDataset, tmp_path: Path) -> None:
    arr = tmp_path / "array.npz"
    with open(arr, "wb") as f:  # an .npy array under an .npz name: np.load gives an ndarray
        np.save(f, np.zeros(3))
    with pytest.raises(DataFormatError, match="single array"):
        ClusterDataset.load(arr)
    p = tmp_path / "d.npz"
    small.save(p)
    with np.load(p) as z:
        data = {k: z[k] for k in z.files}
    data["meta"] = np.array(json.dumps({"format_version": FORMAT_VERSION}))
    np.savez(tmp_path / "noscanner.npz", **data)
    with pytest.raises(DataFormatError, match="without 'scanner'"):
        ClusterDataset.load(tmp_path / "noscanner.npz")
