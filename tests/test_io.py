import json

import numpy as np
import pytest

from pinvsc.io import read_json, write_json, write_text


def test_write_json_round_trip(tmp_path):
    p = write_json(tmp_path / "r.json", {"a": np.float64(1.5), "b": np.arange(3), "c": np.inf, "d": np.bool_(True)})
    assert json.loads(p.read_text()) == {"a": 1.5, "b": [0, 1, 2], "c": "inf", "d": True}
    assert read_json(p)["c"] == float("inf")


def test_failed_write_keeps_old_file(tmp_path):
    p = write_text(tmp_path / "x.txt", "old")

    with pytest.raises(TypeError):
        write_json(p, {"x": object()})  # not JSON-serialisable: fails before the rename
    assert p.read_text() == "old"
    assert [f.name for f in tmp_path.iterdir()] == ["x.txt"]
