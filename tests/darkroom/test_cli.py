import json

import pytest

from software.darkroom.cli import build_parser, main

CMDS = ["replay", "compare", "models", "simulate", "track", "listen", "plot", "import-config",
        "motion", "station-poses", "calib-fit", "selfcal"]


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


def test_station_poses_writes_a_file_the_tracker_loads(tmp_path, session, capsys):
    from .conftest import REC, REC_JSON
    from software.darkroom.recfile import read_libsurvive_config, stations_from_config
    out = tmp_path / "stations.json"
    assert main(["station-poses", str(REC), "--json", str(REC_JSON), "--out", str(out)]) == 0
    assert "vs libsurvive" in capsys.readouterr().out
    st = stations_from_config(read_libsurvive_config(out), out)
    assert [s.index for s in st] == [0, 1] and st[1].cal == session.stations[1].cal


def test_new_commands_errors_without_traceback(tmp_path, capsys):
    assert main(["selfcal", str(tmp_path / "none.drec"), "--out", str(tmp_path / "o.yaml")]) == 2
    assert main(["station-poses", str(tmp_path / "none.rec.gz"), "--json", str(tmp_path / "none.json")]) == 2
    err = capsys.readouterr().err
    assert "none.drec" in err and "none.json" in err and "Traceback" not in err
