"""Review round eight: the dataset cache, saving and loading detectors, negative bags, odometry."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import perception.datasets as datasets
from estimation.errors import DataFormatError, ModelFormatError, ValidationError
from perception.classifiers.model import ClusterClassifier
from perception.datasets import DatasetConfig, load_or_generate
from perception.io import write_run
from perception.pipeline import MODELS_DIR, LaserDetector
from perception.poses import sensor_poses
from perception.scan import LaserScan


def test_a_cache_of_another_generator_is_not_read_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # the key was config + seed + format only: a cache written before the generator changed
    # (the urg04lx preset's beams, range_max readings) trained on stale clusters
    cfg = DatasetConfig(n_trials=2, total_frames=12)
    load_or_generate(cfg, seed=3, cache_dir=tmp_path, progress=False)
    monkeypatch.setattr(datasets, "GENERATOR_VERSION", datasets.GENERATOR_VERSION + 1)
    load_or_generate(cfg, seed=3, cache_dir=tmp_path, progress=False)
    assert len(list(tmp_path.glob("clusters_*.npz"))) == 2


def _shipped_copy(tmp_path: Path) -> Path:
    d = tmp_path / "models"
    d.mkdir()
    for name in ("wheelchair_pipeline.json", "wheelchair_detector.safetensors", "wheelchair_orientation.safetensors"):
        shutil.copy(MODELS_DIR / name, d / name)
    return d


def test_a_failed_save_leaves_the_files_that_were_there(tmp_path: Path) -> None:
    # the new detector was written, then the orientation model's np.int64 metadata raised:
    # the folder held the new detector beside the old orientation model and threshold, and loaded
    d = _shipped_copy(tmp_path)
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    det = LaserDetector.default()
    ori = dataclasses.replace(det.orientation_model, metadata={"n_scans": np.int64(5)})
    changed = dataclasses.replace(det, threshold=0.9, orientation_model=ori,
                                  detector=dataclasses.replace(det.detector, metadata={"run": 2}))
    with pytest.raises(ValidationError, match=r"metadata\['n_scans'\]: expected JSON types.*int64"):
        changed.save(d)
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before  # and no partial file left
    assert LaserDetector.load(d).threshold == det.threshold


def test_save_refuses_a_model_its_extractor_does_not_fit(tmp_path: Path) -> None:
    wheelchair, leg = LaserDetector.default(), LaserDetector.default("leg")
    odd = ClusterClassifier(leg.detector.extractor, wheelchair.detector.model, wheelchair.detector.calibrator)
    with pytest.raises(ValidationError, match=r"model: has \d+ inputs, its extractor's layout \d+"):
        odd.save(tmp_path / "odd.safetensors")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("edit", ["empty segmenter", "format true", "format 1.0"])
def test_a_pipeline_file_must_say_every_setting(tmp_path: Path, edit: str) -> None:
    d = _shipped_copy(tmp_path)
    path = d / "wheelchair_pipeline.json"
    cfg = json.loads(path.read_text())
    if edit == "empty segmenter":  # loaded the defaults: 1 detection where the file's gave 18
        cfg["segmenter"] = {}
        match = "segmenter: .* has no 'eps' setting"
    else:
        cfg["format_version"] = True if edit == "format true" else 1.0
        match = "format_version"
    path.write_text(json.dumps(cfg))
    with pytest.raises(ModelFormatError, match=match):
        LaserDetector.load(d)


def test_training_reads_every_negative_message_before_it_starts(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    # a bad message failed after the segmenter search and 24 datasets (minutes), with advice
    # (--skip-invalid) that `wheelsense train` did not have
    import perception.classifiers.train as train
    import perception.io as pio

    bag = tmp_path / "neg.bag"
    write_run(bag, [LaserScan(np.ones(5), angle_min=0.0, angle_increment=0.1, stamp=0.1 * k) for k in range(3)])
    real_iter = pio.iter_scans

    def bad_second(path: object, topic: object, skip_invalid: bool = False, *rest: object):  # type: ignore[no-untyped-def]
        for k, scan in enumerate(real_iter(path, topic, skip_invalid, *rest)):  # type: ignore[arg-type]
            if k == 1 and not skip_invalid:
                raise DataFormatError("neg.bag, /scan message 1 is no valid scan")
            yield scan

    monkeypatch.setattr(pio, "iter_scans", bad_second)

    def no_training(*args: object, **kwargs: object) -> None:
        raise AssertionError("training started before the negatives were read")

    monkeypatch.setattr(train, "tuned_segmenter", no_training)
    with pytest.raises(DataFormatError, match="message 1 is no valid scan"):
        train.train_default_models(tmp_path / "out", negative_bags=[bag], progress=False)
    with pytest.raises(AssertionError, match="training started"):  # skipped: it gets to training
        train.train_default_models(tmp_path / "out", negative_bags=[bag], progress=False, skip_invalid=True)


def test_auto_poses_say_where_the_odometry_is(tmp_path: Path) -> None:
    # an Odometry topic of another name fell back to a stationary sensor without a word
    bag = tmp_path / "w.bag"
    scans = [LaserScan(np.ones(3), angle_min=0.0, angle_increment=0.1, stamp=0.1 * k) for k in range(3)]
    write_run(bag, scans, odom_poses=[(0.1 * k, 0.0, 0.0) for k in range(3)], odom_topic="/wheel/odom")
    sp = sensor_poses(bag, "laser", [0.0, 0.1, 0.2])
    assert sp.frame == "" and "Odometry on /wheel/odom: pass odom_topic" in sp.source
    moving = sensor_poses(bag, "laser", [0.0, 0.1, 0.2], odom_topic="/wheel/odom")
    np.testing.assert_allclose(moving.poses[:, 0], [0.0, 0.1, 0.2], atol=1e-9)


def test_a_failed_save_leaves_no_temporary(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # a full disk while the pipeline JSON was written left ".wheelchair_pipeline.json.partial"
    import errno

    d = _shipped_copy(tmp_path)
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    real_write = Path.write_text

    def full_disk(self: Path, text: str, *args: object, **kwargs: object) -> int:
        real_write(self, text[:10])
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "write_text", full_disk)
    with pytest.raises(OSError, match="No space left"):
        dataclasses.replace(LaserDetector.default(), threshold=0.9).save(d)
    monkeypatch.undo()
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before


def test_a_folder_in_place_of_a_model_file_is_refused_before_any_rename(tmp_path: Path) -> None:
    d = _shipped_copy(tmp_path)
    (d / "wheelchair_pipeline.json").unlink()
    (d / "wheelchair_pipeline.json").mkdir()
    before = (d / "wheelchair_detector.safetensors").read_bytes()
    with pytest.raises(ValidationError, match="is a folder, expected a model file"):
        dataclasses.replace(LaserDetector.default(), threshold=0.9).save(d)
    assert (d / "wheelchair_detector.safetensors").read_bytes() == before
    assert not [p.name for p in d.iterdir() if p.name.endswith(".partial")]
    with pytest.raises(ValidationError, match="is a folder, expected a model file name"):
        LaserDetector.default().detector.save(d / "wheelchair_pipeline.json")


def test_metadata_with_a_circular_reference_is_named() -> None:
    loop: dict[str, object] = {}
    loop["self"] = loop
    det = LaserDetector.default()
    with pytest.raises(ValidationError, match=r"metadata\['loop'\]"):
        dataclasses.replace(det.detector, metadata={"loop": loop})._document()


def test_with_background_names_a_distance_that_is_no_range() -> None:
    from perception.classifiers.legs import with_background

    scan = LaserScan(np.array([1.0, np.inf, 2.0]), angle_min=0.0, angle_increment=0.01, range_max=5.0)
    for bad in ("3", True, 0.0, 5.0, np.nan):
        with pytest.raises(ValidationError, match="distance: expected a range"):
            with_background(scan, bad)  # type: ignore[arg-type]
    assert with_background(scan, 3.0).ranges.tolist() == [1.0, 3.0, 2.0]


def test_the_cache_key_does_not_depend_on_numpy_printing() -> None:
    from perception.datasets import _preset_key

    key = _preset_key("lms200")
    with np.printoptions(legacy="1.25"):
        assert _preset_key("lms200") == key
    assert key["angle_min"] == pytest.approx(-np.pi / 2)


_TABLE = ((0.2, 0.0), (0.0, -0.1), (0.0, 0.0), (-0.1, 0.0), (0.0, 0.1), (0.0, 0.0))


def test_the_centre_offset_of_the_orientation_class_by_hand() -> None:
    # Three points at x = 2 m: centroid (2, 0), ray u = (1, 0), v = (0, 1). centre_offset 0.03.
    det = dataclasses.replace(LaserDetector.default(), centre_offset=0.03, centre_sigma=(0.1, 0.05),
                              centre_offset_by_class=_TABLE)
    pts = np.array([[2.0, 0.1], [2.0, 0.0], [2.0, -0.1]])
    base_pos, base_cov = dataclasses.replace(det, centre_offset_by_class=None)._measurement(pts)
    np.testing.assert_allclose(base_pos, [2.03, 0.0], atol=1e-15)
    # front for sure: moved 0.2 m along the ray, covariance unchanged (no spread)
    pos, cov = det._measurement(pts, np.eye(6)[0])
    np.testing.assert_allclose(pos, [2.23, 0.0], atol=1e-15)
    np.testing.assert_allclose(cov, base_cov, atol=1e-15)
    # half front, half right45: mean (0.1, -0.05); spread 0.25 (o0 - o1)(o0 - o1)^T, o0 - o1 = (0.2, 0.1)
    pos, cov = det._measurement(pts, np.array([0.5, 0.5, 0, 0, 0, 0]))
    np.testing.assert_allclose(pos, [2.13, -0.05], atol=1e-15)
    np.testing.assert_allclose(cov - base_cov, 0.25 * np.outer([0.2, 0.1], [0.2, 0.1]), atol=1e-15)


def test_the_class_offsets_are_saved_loaded_and_checked(tmp_path: Path) -> None:
    det = dataclasses.replace(LaserDetector.default(), centre_offset_by_class=_TABLE)
    det.save(tmp_path / "m")
    assert LaserDetector.load(tmp_path / "m").centre_offset_by_class == _TABLE
    with pytest.raises(ValidationError, match=r"centre_offset_by_class: expected \(6, 2\) offsets"):
        dataclasses.replace(det, centre_offset_by_class=_TABLE[:5])
    with pytest.raises(ValidationError, match="under 1 m"):
        dataclasses.replace(det, centre_offset_by_class=((1.5, 0.0),) + _TABLE[1:])
    assert LaserDetector.default().centre_offset_by_class is not None  # shipped, tools/centre_offsets.py
