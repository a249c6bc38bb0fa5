"""posefix from Python: correct a robot log (MCAP) with a landmark map, read the result back.

    import posefix
    summary = posefix.run("drive.mcap", "drive.corrected.mcap", max_pair_distance=0.3)
    out = posefix.read("drive.corrected.mcap")
    out.poses[["x", "y", "truth_x", "truth_y"]]

Both calls run in Rust (the posefix library) without holding the GIL.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Dict, Optional, Union

import numpy as np

from . import _posefix
from ._posefix import PosefixError

__all__ = ["run", "read", "parameters", "Output", "PosefixError", "STATUS_NAMES"]
__version__ = _posefix.__version__

PathLike = Union[str, "os.PathLike[str]"]

#: The status codes of ``/posefix/alignment``, as ``read()``'s ``status`` column holds them.
STATUS_NAMES = {
    0: "corrected",
    1: "too few pairs",
    2: "degenerate",
    3: "predicted",
    4: "lost",
    5: "relocalized",
}


def run(input: PathLike, output: PathLike, landmarks: Optional[PathLike] = None, **params: Any) -> Dict[str, Any]:
    """Correct the log ``input`` into ``output``, as ``posefix run INPUT -o OUTPUT`` does.

    ``landmarks`` is the landmark map file (JSON, CSV or the lecture's text); without it, the
    map attached to the input (``landmarks.json``). ``params`` are the parameters of
    ``posefix run``, named as in its config file (``--max-pair-distance`` is
    ``max_pair_distance=``); ``parameters()`` lists them with their help and defaults.

    Returns the summary as a dict: the JSON ``posefix run --summary`` writes.

    Raises ``TypeError`` for an unknown parameter (naming it), ``ValueError`` for a value of the
    wrong type or out of range (naming the parameter and what it takes), and ``PosefixError``
    when the run fails (naming the file and why).
    """
    if landmarks is not None:
        params["landmarks"] = os.fspath(landmarks)
    text = _posefix.run(os.fspath(input), os.fspath(output), **params)
    return json.loads(text)


def parameters() -> Dict[str, Dict[str, Optional[str]]]:
    """Every parameter ``run()`` takes: name -> {"help": ..., "default": ...} (the default as
    ``posefix run --help`` shows it, None where it has none to show)."""
    return {name: {"help": help, "default": default} for name, help, default in _posefix.parameters()}


@dataclass
class Output:
    """A posefix output read back by ``read()``. Each table is a pandas DataFrame, or a dict of
    numpy arrays (column name -> array) without pandas.

    ``poses``: one row per aligned scan, in file order:
        ``stamp_ns`` (int, the scan's header stamp), ``time`` (s, the same as a float),
        ``x``, ``y``, ``yaw`` (the corrected pose, map frame, m and rad),
        ``odom_x``, ``odom_y``, ``odom_yaw`` (the odometry alone, placed in the map by the
        initial pose: ``/posefix/odometry``),
        ``truth_x``, ``truth_y``, ``truth_yaw`` (the ground truth nearest in stamp within
        10 ms, as ``posefix eval`` matches it; NaN where none, ``truth_yaw`` NaN for a truth
        without heading),
        ``status`` (the code, see ``STATUS_NAMES``; -1 for one this posefix does not know),
        ``status_name``, ``detections``, ``pairs``, ``inliers``, ``outliers``,
        ``residual_rms`` (m): ``/posefix/alignment``.
    ``pairs``: one row per paired detection (long format):
        ``scan`` (the row of ``poses``), ``stamp_ns``, ``time``,
        ``detection`` (its index among the scan's detections), ``detection_x``,
        ``detection_y`` (the detected cylinder centre placed by the corrected pose,
        ``/posefix/detections``),
        ``landmark`` (the landmark it was paired with, as ``/posefix/alignment``'s
        ``landmarks`` records it: its index in the map, which is its row of ``landmarks``),
        ``landmark_id``, ``landmark_x``, ``landmark_y`` and ``distance`` (m, between the
        detection and the landmark; the last four -1 or NaN for a landmark the map does not
        have). The output of a posefix before that field records which detections
        were paired but not with which landmark: there, each is given the map's nearest
        landmark.
    ``truth``: the ground truth as logged: ``stamp_ns``, ``time``, ``x``, ``y``, ``yaw``.
    ``landmarks``: the landmark map the run used: ``id``, ``x``, ``y``, ``diameter`` (the
        ``landmarks.json`` attachment, or what ``/posefix/landmarks`` draws when the run was
        given another map: its diameters as drawn, 0.1 m where the map gave none).
    """

    poses: Any
    pairs: Any
    truth: Any
    landmarks: Any


def _table(columns: Dict[str, list], pandas: bool) -> Any:
    arrays = {}
    for name, values in columns.items():
        if name in ("status_name",):
            arrays[name] = np.array(values, dtype=object)
        elif name in ("stamp_ns", "status", "detections", "pairs", "inliers", "outliers", "scan", "detection", "landmark", "landmark_id", "id"):
            arrays[name] = np.array(values, dtype=np.int64)
        else:
            arrays[name] = np.array(values, dtype=np.float64)
    if pandas:
        import pandas as pd

        return pd.DataFrame(arrays)
    return arrays


def _have_pandas() -> bool:
    try:
        import pandas  # noqa: F401
    except ImportError:
        return False
    return True


def read(output: PathLike, truth_topic: str = "/ground_truth", pandas: Optional[bool] = None) -> Output:
    """Read the output of a run back: corrected poses, odometry, truth, statuses and pairs.

    ``truth_topic`` is the ground truth's topic (the columns are NaN, the table empty, when the
    log has none). ``pandas``: DataFrames (True), dicts of numpy arrays (False), or
    DataFrames where pandas is installed (None). See ``Output`` for the columns.

    Raises ``PosefixError`` naming the file when it cannot be read or is not a posefix output.
    """
    if pandas is None:
        pandas = _have_pandas()
    tables = _posefix.read(os.fspath(output), truth_topic)
    return Output(**{name: _table(columns, pandas) for name, columns in tables.items()})
