"""A cluster classifier (features + model + calibrator) and its pickle-free file format.

File format (version :data:`FORMAT_VERSION`): one ``.safetensors`` file. Its
tensors are the model's arrays; its string metadata holds one key,
``"wheelsense"``, a JSON document with ``format_version``, ``kind`` (model
class), ``params`` (hyper-parameters and learned scalars), ``layout`` and
``fingerprint`` (the feature layout, see :class:`perception.features.FeatureExtractor`),
``calibrator``, free ``metadata`` (metrics, confusion matrices, training
configuration; JSON types only), ``sha256`` (a digest of the arrays) and
``header_sha256`` (of the rest of the document); :meth:`ClusterClassifier.load`
requires both and checks them. Nothing in the file is executed on load: a model
kind is looked up in a fixed table and rebuilt from arrays.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimation.errors import ModelFormatError, ValidationError
from perception.classifiers.base import ClassifierBase
from perception.classifiers.boosting import AdaBoostDetector
from perception.classifiers.calibration import Calibrator
from perception.classifiers.cnn import CNNDetector
from perception.classifiers.ensemble import MeanEnsembleDetector
from perception.classifiers.forest import RandomForestDetector
from perception.classifiers.gbdt import GradientBoostingDetector
from perception.classifiers.mlp import MLPDetector, OrientationMLP
from perception.features import FeatureExtractor, _Pack

__all__ = ["FORMAT_VERSION", "MODEL_KINDS", "ClusterClassifier"]

#: Version of the saved-model format; files of another version are refused.
FORMAT_VERSION = 1

#: Model kinds a file (or a member of a ``mean_ensemble``) may name, and the class that rebuilds each.
MODEL_KINDS: dict[str, type[ClassifierBase]] = {
    c.kind: c
    for c in (RandomForestDetector, AdaBoostDetector, MLPDetector, OrientationMLP, CNNDetector,
              MeanEnsembleDetector, GradientBoostingDetector)
}


def discard_files(paths: Sequence[Path]) -> None:
    """Remove the temporaries of a failed save (those already gone or renamed are skipped).

    Parameters
    ----------
    paths : sequence of Path
        The temporaries.
    """
    for tmp in paths:
        with suppress(OSError):
            tmp.unlink(missing_ok=True)


def place_files(placed: Sequence[tuple[Path, Path]]) -> None:
    """Rename each written temporary onto its target, ``(temporary, target)`` pairs.

    Every target is checked first (a folder there would make ``os.replace`` fail part way);
    on any failure the temporaries still there are removed. Each rename is atomic, the set
    of them is not.

    Parameters
    ----------
    placed : sequence of (Path, Path)
        Each written temporary and the file it becomes.

    Raises
    ------
    ValidationError
        A target that is a folder.
    """
    try:
        for _, target in placed:
            if target.is_dir():
                raise ValidationError(f"path: {target} is a folder, expected a model file name")
        for tmp, target in placed:
            os.replace(tmp, target)
    except BaseException:
        discard_files([tmp for tmp, _ in placed])
        raise


@dataclass
class ClusterClassifier:
    """Clusters in, calibrated class probabilities out.

    Parameters
    ----------
    extractor : FeatureExtractor
        Fitted feature extractor.
    model : ClassifierBase
        Fitted classifier on the extractor's columns.
    calibrator : Calibrator
        Fitted on validation predictions (``method="none"`` for raw outputs).
    metadata : dict
        JSON-able extra information saved with the model.
    """

    extractor: FeatureExtractor
    model: ClassifierBase
    calibrator: Calibrator = field(default_factory=lambda: Calibrator("none"))
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def classes_(self) -> NDArray[Any]:
        """Class labels, in column order of :meth:`predict_proba`."""
        return self.model.classes_

    def features(
        self, clusters: Sequence[Any], geometric: NDArray[np.float64] | None = None,
        context: NDArray[np.float64] | None = None, scans: NDArray[Any] | None = None,
        neighbours: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float32]:
        """Feature matrix of ``clusters``, shape (M, F) (see :meth:`FeatureExtractor.transform`).

        ``scans`` (M,) names the scan of each cluster when they come from several
        scans (needed by extractors with ``neighbours``; None: one scan);
        ``neighbours`` may pass those columns already computed.

        Parameters
        ----------
        clusters : sequence of (n_i, 2) arrays or Segments, length M
            Cluster points, m, in the sensor frame.
        geometric : ndarray, shape (M, 15), optional
            :func:`~perception.features.geometric_features` of ``clusters``, if already
            computed.
        context : ndarray, shape (M, 6) or (M, 9), optional
            The scan-level columns, for extractors with ``context`` or ``scan_columns``.
        scans : array_like, shape (M,), optional
            Scan id of each cluster.
        neighbours : ndarray, shape (M, 17), optional
            :func:`~perception.features.neighbour_features`, if already computed.

        Returns
        -------
        ndarray of float32, shape (M, F)
            :meth:`FeatureExtractor.transform` of the extractor.
        """
        return self.extractor.transform(clusters, geometric, context, scans, neighbours)

    def predict_proba(
        self, clusters: Sequence[Any], geometric: NDArray[np.float64] | None = None,
        context: NDArray[np.float64] | None = None, scans: NDArray[Any] | None = None,
        neighbours: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Calibrated probabilities, shape (M, C).

        Parameters
        ----------
        clusters : sequence of (n_i, 2) arrays or Segments, length M
            Cluster points, m, in the sensor frame.
        geometric, context, scans, neighbours : optional
            As in :meth:`features`.

        Returns
        -------
        ndarray of float64, shape (M, C)
            The calibrator's transform of the model's ``predict_proba`` of
            :meth:`features`; columns in :attr:`classes_` order.
        """
        return self.calibrator.transform(
            self.model.predict_proba(self.features(clusters, geometric, context, scans, neighbours)))

    def _predict_proba_packed(
        self, pack: _Pack, geometric: NDArray[np.float64] | None = None,
        context: NDArray[np.float64] | None = None, neighbours: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """:meth:`predict_proba` of the clusters of ``pack`` (one scan), reusing its cached columns."""
        x = self.extractor._transform(pack.pts, geometric, context, None, neighbours, pack)
        return self.calibrator.transform(self.model.predict_proba(x))

    def save(self, path: str | Path) -> Path:
        """Write the model to ``path`` (``.safetensors``); returns the path.

        The file is written beside ``path`` and renamed onto it, so a failed save leaves the
        file that was there.

        Parameters
        ----------
        path : str or Path
            Output file; missing parent folders are created, an existing file is replaced.

        Returns
        -------
        Path
            ``Path(path)``.

        Raises
        ------
        ValidationError
            For metadata that JSON cannot hold (named by key; a dict's keys must be of one type,
            since the header is written with sorted keys), or a model whose input count is
            not its extractor's (``load`` would refuse the file).
        """
        p = Path(path)
        if p.is_dir():  # before the write
            raise ValidationError(f"path: {p} is a folder, expected a model file name")
        place_files([(self._write_unplaced(p), p)])
        return p

    def _document(self) -> tuple[dict[str, NDArray[Any]], str]:
        """The arrays and the header text of the file: everything that can fail, before a write."""
        n_in = getattr(self.model, "n_features_in_", None)
        if n_in is not None and n_in != self.extractor.n_features:
            raise ValidationError(f"model: has {n_in} inputs, its extractor's layout {self.extractor.n_features} "
                                  "(the file would not load)")
        params, arrays = self.model.get_state()
        arrays = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
        for key, value in (self.metadata or {}).items():
            try:
                # sorted as the header is written below: a dict with both int and str keys failed there
                # with a bare TypeError ("'<' not supported between instances of 'str' and 'int'")
                json.dumps(value, sort_keys=True)
            except (TypeError, ValueError) as exc:  # np.int64 ("not JSON serializable"), a circular reference
                raise ValidationError(f"metadata[{key!r}]: expected JSON types (str, int, float, bool, None, "
                                      f"lists and dicts of them, each dict's keys of one type), got "
                                      f"{type(value).__name__}: {exc}") from exc
        try:
            json.dumps(self.metadata or {}, sort_keys=True)
        except (TypeError, ValueError) as exc:  # the top-level keys: every value passed above
            raise ValidationError(f"metadata: expected str (or int, float, bool, None) keys of one type, which "
                                  f"the header sorts, got {list(self.metadata)!r}: {exc}") from exc
        doc = {
            "format_version": FORMAT_VERSION,
            "sha256": _arrays_digest(arrays),
            "kind": self.model.kind,
            "params": params,
            "layout": self.extractor.layout(),
            "fingerprint": self.extractor.fingerprint,
            "calibrator": self.calibrator.to_json(),
            "metadata": self.metadata,
        }
        # the rest of the header is covered too: an edited class order or calibrator loads
        # as a model that is silently wrong (the arrays' digest cannot see it)
        doc["header_sha256"] = _header_digest(json.loads(json.dumps(doc)))
        return arrays, json.dumps(doc, sort_keys=True)

    def _write_unplaced(self, path: Path) -> Path:
        """Write the file as a hidden temporary beside ``path`` and return its name (the caller
        renames it into place); nothing is left when this raises."""
        from safetensors.numpy import save_file

        arrays, header = self._document()
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.partial")
        try:
            save_file(arrays, str(tmp), metadata={"wheelsense": header})
        except BaseException:
            discard_files([tmp])
            raise
        return tmp

    @staticmethod
    def read_header(path: str | Path) -> dict[str, Any]:
        """The JSON document of a saved model, without loading its arrays.

        Parameters
        ----------
        path : str or Path
            A ``.safetensors`` file written by :meth:`save`.

        Returns
        -------
        dict of str to object
            The ``"wheelsense"`` header: ``format_version``, ``kind``, ``params``,
            ``layout``, ``fingerprint``, ``calibrator``, ``metadata`` and the digests
            ``sha256`` and ``header_sha256``. Neither digest is checked here.

        Raises
        ------
        ModelFormatError
            Missing or unreadable file, or no wheelsense header.
        """
        from safetensors import safe_open

        p = Path(path)
        if not p.is_file():
            raise ModelFormatError(f"path: no such model file: {p}")
        try:
            with safe_open(str(p), framework="numpy") as f:
                meta = f.metadata() or {}
        except Exception as exc:  # safetensors raises its own error types for damaged files
            raise ModelFormatError(f"path: {p} is not a safetensors model file: {exc}") from exc
        if "wheelsense" not in meta:
            raise ModelFormatError(f"path: {p} has no 'wheelsense' header; not a wheelsense model")
        try:
            doc: dict[str, Any] = json.loads(meta["wheelsense"])
        except json.JSONDecodeError as exc:
            raise ModelFormatError(f"path: {p} has a damaged header: {exc}") from exc
        if not isinstance(doc, dict):
            raise ModelFormatError(f"path: {p} has a damaged header: expected a JSON object, got "
                                   f"{type(doc).__name__}")
        return doc

    @classmethod
    def load(cls, path: str | Path, expected_fingerprint: str | None = None) -> ClusterClassifier:
        """Read a model saved by :meth:`save`.

        Parameters
        ----------
        path : str or Path
        expected_fingerprint : str, optional
            The feature layout the caller will feed; another layout is refused.

        Returns
        -------
        ClusterClassifier
            The extractor, fitted model, calibrator and metadata of the file, after
            both digests and the layout fingerprint were checked.

        Raises
        ------
        ModelFormatError
            Another format version, an unknown model kind, a feature layout other
            than ``expected_fingerprint``, or a header that does not match the file.
        """
        from safetensors.numpy import load_file

        doc = cls.read_header(path)
        version = doc.get("format_version")
        if type(version) is not int or version != FORMAT_VERSION:  # true and 1.0 equal 1 in Python
            raise ModelFormatError(
                f"format_version: {path} has version {version!r}, this wheelsense reads "
                f"version {FORMAT_VERSION}; retrain with `wheelsense train`"
            )
        # Both digests are required: with them removed, every edit (a reversed class order, negated
        # leaf values, moved child pointers) loaded silently or failed deep inside numpy.
        missing = [k for k in ("header_sha256", "sha256") if k not in doc]
        if missing:
            raise ModelFormatError(f"{'/'.join(missing)}: {path} carries no digest of its "
                                   f"{' and '.join('header' if k == 'header_sha256' else 'arrays' for k in missing)}"
                                   "; it was edited, or written by a development version: retrain or save it again")
        if doc["header_sha256"] != _header_digest(doc):
            raise ModelFormatError(f"header_sha256: the header of {path} does not match its digest; "
                                   "the file was edited or damaged")
        kind = doc.get("kind")
        if not isinstance(kind, str) or kind not in MODEL_KINDS:
            raise ModelFormatError(
                f"kind: {path} holds a model of kind {kind!r}, expected one of {sorted(MODEL_KINDS)}"
            )
        try:
            extractor = FeatureExtractor.from_layout(doc["layout"])
        except (KeyError, TypeError, AttributeError, ValueError) as exc:  # ValidationError is a ValueError
            raise ModelFormatError(f"layout: {path} has an unreadable feature layout: {exc}") from exc
        if extractor.fingerprint != doc.get("fingerprint"):
            raise ModelFormatError(
                f"fingerprint: {path} says {doc.get('fingerprint')} but its layout hashes to "
                f"{extractor.fingerprint}; the file was altered"
            )
        if expected_fingerprint is not None and extractor.fingerprint != expected_fingerprint:
            raise ModelFormatError(
                f"fingerprint: {path} was trained on feature layout {extractor.fingerprint}, "
                f"expected {expected_fingerprint}"
            )
        arrays = load_file(str(path))
        if doc["sha256"] != _arrays_digest(arrays):
            raise ModelFormatError(f"sha256: the arrays of {path} do not match the digest in its header; "
                                   "the file was damaged or altered")
        try:
            model = MODEL_KINDS[kind].from_state(doc["params"], arrays)
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise ModelFormatError(f"params: {path} does not hold a complete {kind}: {exc}") from exc
        if model.n_features_in_ != extractor.n_features:
            raise ModelFormatError(
                f"n_features_in: {path} model has {model.n_features_in_} inputs, its layout "
                f"{extractor.n_features}"
            )
        try:
            calibrator = Calibrator.from_json(doc["calibrator"])
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise ModelFormatError(f"calibrator: {path} has no readable calibrator: {exc}") from exc
        metadata = doc.get("metadata", {})
        if not isinstance(metadata, dict):
            raise ModelFormatError(f"metadata: {path} holds {type(metadata).__name__}, expected a JSON object")
        return cls(extractor, model, calibrator, dict(metadata))


def _header_digest(doc: dict[str, Any]) -> str:
    """SHA-256 of the header document without its ``header_sha256``: its JSON with sorted keys,
    no spaces, ASCII only (the same text whatever order or spacing the file stores)."""
    import hashlib

    rest = {k: v for k, v in doc.items() if k != "header_sha256"}
    text = json.dumps(rest, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def _arrays_digest(arrays: dict[str, NDArray[Any]]) -> str:
    """SHA-256 over the arrays in name order: each name, dtype, shape and bytes."""
    import hashlib

    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()
