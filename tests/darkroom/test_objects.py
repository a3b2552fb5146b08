import json

import numpy as np
import pytest

from software.darkroom.errors import ConfigError
from software.darkroom.objects import load_objects, object_from_steamvr, save_objects


def test_json_and_yaml_roundtrip(tmp_path):
    cfg = {"objects": [{"id": "a", "sensors": [{"position": [0, 0, 0.01], "normal": [0, 0, 2]},
                                               {"position": [0.02, 0, 0], "normal": [1, 0, 0]}]},
                       {"id": "b", "positions": [[0, 0, 0]], "normals": [[0, 1, 0]], "channels": [7]}]}
    (tmp_path / "o.json").write_text(json.dumps(cfg))
    objs = load_objects(tmp_path / "o.json")
    assert [o.id for o in objs] == ["a", "b"]
    np.testing.assert_allclose(objs[0].normals[0], [0, 0, 1])  # normalised
    assert objs[1].channels.tolist() == [7] and objs[0].channels.tolist() == [0, 1]
    save_objects(objs, tmp_path / "o.yaml")
    again = load_objects(tmp_path / "o.yaml")
    np.testing.assert_allclose(again[0].points, objs[0].points)


@pytest.mark.parametrize("obj,field", [
    ({"sensors": [{"position": [0, 0, 0], "normal": [0, 0, 1]}]}, "objects[0].id"),
    ({"id": "x", "positions": [[0, 0]], "normals": [[0, 0, 1]]}, "objects[0].positions"),
    ({"id": "x", "positions": [[0, 0, 0]], "normals": [[0, 0, 1], [1, 0, 0]]}, "objects[0].normals"),
    ({"id": "x", "sensors": [{"position": [0, 0, 0]}]}, "objects[0].sensors[0].normal"),
    ({"id": "x", "positions": [[0, 0, 0]], "normals": [[0, 0, 1]], "channels": [5000]}, "objects[0].channels"),
])
def test_bad_config_names_file_and_field(tmp_path, obj, field):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(obj))
    with pytest.raises(ConfigError) as e:
        load_objects(f)
    assert str(f) in str(e.value) and repr(field) in str(e.value)


def test_syntax_error_names_file(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("id: [unclosed\n")
    with pytest.raises(ConfigError, match="bad.yaml"):
        load_objects(f)


def test_steamvr_import_head_frame(session):
    cfg = session.recording.configs["T20"]
    raw = object_from_steamvr(cfg, "T20", frame="trackref")
    head = object_from_steamvr(cfg, "T20")
    assert len(raw) == 24 == len(head)
    # a rigid transform: pairwise distances unchanged, but positions moved
    d = lambda p: np.linalg.norm(p[:, None] - p[None], axis=-1)  # noqa: E731
    np.testing.assert_allclose(d(raw.points), d(head.points), atol=1e-12)
    assert np.max(np.abs(raw.points - head.points)) > 0.01
    with pytest.raises(ConfigError, match="lighthouse_config"):
        object_from_steamvr({}, "x")
