import json

import pytest

from software.darkroom.cli import build_parser, main

CMDS = ["replay", "compare", "models", "simulate", "track", "listen", "plot", "import-config"]


@pytest.mark.parametrize("cmd", CMDS)
def test_help(cmd, capsys):
    with pytest.raises(SystemExit) as e:
        main([cmd, "--help"])
    assert e.value.code == 0 and "usage" in capsys.readouterr().out


def test_bad_object_config_is_one_line_error(tmp_path, capsys):
    f = tmp_path / "o.json"
    f.write_text(json.dumps({"id": "x", "positions": [[0, 0, 0]], "normals": "up"}))
    rc = main(["simulate", "--objects", str(f), "--duration", "0.1"])
    err = capsys.readouterr().err
    assert rc == 2 and "o.json" in err and "normals" in err and "Traceback" not in err


def test_missing_file_error(tmp_path, capsys):
    assert main(["track", str(tmp_path / "nope.drec")]) == 2
    assert "nope.drec" in capsys.readouterr().err


def test_simulate_then_track(tmp_path, capsys):
    d = tmp_path / "s.drec"
    assert main(["simulate", "--duration", "0.5", "--drec", str(d)]) == 0
    out = capsys.readouterr().out
    true = json.loads(out.split("true position ")[1].splitlines()[0])
    assert main(["track", str(d), "--csv", str(tmp_path / "p.csv")]) == 0
    from software.darkroom.outputs import read_pose_csv
    rows = read_pose_csv(tmp_path / "p.csv")
    assert len(rows) >= 10
    assert abs(rows[-1]["x"] - true[0]) < 2e-3 and abs(rows[-1]["y"] - true[1]) < 2e-3


def test_import_config(tmp_path, session):
    from .conftest import REC
    from software.darkroom.objects import load_objects
    out = tmp_path / "objs.yaml"
    assert main(["import-config", str(REC), "--out", str(out)]) == 0
    assert [o.id for o in load_objects(out)] == ["HMD", "T20"]


def test_parser_builds():
    assert build_parser().prog.startswith("python -m software.darkroom")
