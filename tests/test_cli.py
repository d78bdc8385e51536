"""The ``spallsim`` command line: simulate to Parquet, reproduce the paper, one-line errors."""

import json
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

from spallsim.cli import main
from spallsim.gen import Bearing, Operating, OuterRaceDefect, simulate

DURATION_S, FS = 0.05, 48000.0
ARGS = ["--bearing", "6205", "--length-mm", "1.1", "--depth-mm", "0.25", "--rpm", "1200", "--load-n", "1000",
        "--duration-s", str(DURATION_S), "--fs-hz", str(FS)]


def _run_error(capsys, argv):
    """main(argv) must fail with status 2 and exactly one stderr line; returns that line."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("spallsim: error: ")
    return err


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("simulate") / "run.parquet"
    assert main(["simulate", *ARGS, "--out", str(out)]) == 0
    return out


def test_simulate_writes_signals_and_metadata(written):
    table = pq.read_table(written)
    assert table.num_rows == round(DURATION_S * FS)
    assert table.column_names == ["t_s", "acceleration_m_s2", "inner_race_acceleration_x_m_s2",
                                  "inner_race_acceleration_y_m_s2"]
    meta = json.loads(table.schema.metadata[b"spallsim"])
    assert meta["defects"] == [{"kind": "outer_race", "length_mm": 1.1, "depth_mm": 0.25, "angle_deg": 0.0,
                                "profile": [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]]}]
    assert meta["bearing"]["n_balls"] == 9 and meta["operating"] == {
        "rpm": 1200.0, "load_n": 1000.0, "load_angle_deg": 0.0, "rotating_load_n": 0.0, "rotating_load_angle_deg": 0.0}
    assert meta["fs_hz"] == FS and meta["duration_s"] == DURATION_S and "shaft_stiffness_n_m" in meta["dynamics"]
    assert meta["spallsim_version"] and meta["events"]


def test_simulate_events_agree_with_the_engine(written):
    events = json.loads(pq.read_schema(written).metadata[b"spallsim"])["events"]
    direct = simulate(Bearing.from_catalog("6205"), OuterRaceDefect(1.1, 0.25), Operating(1200, 1000),
                      DURATION_S, FS).events
    assert len(events) == len(direct)
    assert [e["race"] for e in events] == direct["race"].tolist()
    for col in direct.columns.drop("race"):
        got = np.array([np.nan if e[col] is None else e[col] for e in events], dtype=float)
        np.testing.assert_allclose(got, direct[col].to_numpy(dtype=float), rtol=1e-12, equal_nan=True)


def test_simulate_a_ball_defect(tmp_path):
    out = tmp_path / "b.parquet"
    assert main(["simulate", "--fault", "ball", "--ball", "2", "--length-mm", "1", "--depth-mm", "0.1", "--rpm", "1200",
                 "--load-n", "1000", "--duration-s", "0.05", "--out", str(out)]) == 0
    meta = json.loads(pq.read_schema(out).metadata[b"spallsim"])
    assert meta["defects"][0]["kind"] == "ball" and meta["defects"][0]["ball"] == 2
    assert {e["race"] for e in meta["events"]} == {"outer", "inner"} and {e["ball"] for e in meta["events"]} == {2}


def test_healthy_run_with_plot_and_summary_line(capsys, tmp_path):
    out = tmp_path / "h.parquet"
    assert main(["simulate", "--healthy", "--rpm", "600", "--load-n", "500", "--duration-s", "0.01",
                 "--out", str(out), "--plot", str(tmp_path / "h.png")]) == 0
    line = capsys.readouterr().out.strip()
    assert str(out) in line and "480 samples" in line and "0 ball passes" in line
    assert json.loads(pq.read_schema(out).metadata[b"spallsim"])["defects"] == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.parquet", "h.png"]


def test_bad_depth_is_refused_in_one_line_without_a_file(capsys, tmp_path):
    argv = ["simulate", *ARGS, "--out", str(tmp_path / "run.parquet")]
    argv[argv.index("--depth-mm") + 1] = "5"
    assert "depth_mm" in _run_error(capsys, argv)
    assert list(tmp_path.iterdir()) == []


def test_unknown_bearing_suggests_the_closest(capsys, tmp_path):
    argv = ["simulate", *ARGS, "--out", str(tmp_path / "run.parquet")]
    argv[argv.index("--bearing") + 1] = "6250"
    assert "'6205'" in _run_error(capsys, argv)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("out, words", [("run.csv", ".parquet"), ("missing/run.parquet", "does not exist")])
def test_bad_output_path_is_refused(capsys, tmp_path, out, words):
    assert words in _run_error(capsys, ["simulate", *ARGS, "--out", str(tmp_path / out)])
    assert list(tmp_path.iterdir()) == []


def test_argparse_errors_are_one_line(capsys, tmp_path):
    assert "--rpm" in _run_error(capsys, ["simulate", "--length-mm", "1", "--depth-mm", "0.1", "--load-n", "1",
                                          "--out", str(tmp_path / "r.parquet")])


def test_missing_matplotlib_gives_the_install_hint(capsys, tmp_path, monkeypatch):
    for name in ("matplotlib", "matplotlib.figure", "matplotlib.backends.backend_agg"):
        monkeypatch.setitem(sys.modules, name, None)  # importing a None entry raises ImportError
    assert "pip install spallsim[plot]" in _run_error(capsys, ["reproduce", "paper", "--out", str(tmp_path / "o")])
    assert list(tmp_path.iterdir()) == []


def test_reproduce_paper(capsys, tmp_path):
    out = tmp_path / "paper"
    assert main(["reproduce", "paper", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["case1.png", "case2.png", "paper_table.md"]
    printed = capsys.readouterr().out
    t_i = printed.split("T_i = ")[1].split(" samples")[0]
    table = (out / "paper_table.md").read_text()
    assert f"| {t_i} | 23 |" in table
    assert 20 <= float(t_i) <= 27  # docs/model.md case 1: about 23 samples at 48 kHz


def test_reproduce_faults_shows_each_fault_types_line(capsys, tmp_path):
    out = tmp_path / "faults"
    assert main(["reproduce", "faults", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["ball.png", "faults_table.md", "inner_race.png",
                                                     "multiple.png", "outer_race.png"]
    rows = {r.split("|")[1].strip(): [float(x) for x in r.split("|")[2:-1]]
            for r in (out / "faults_table.md").read_text().splitlines() if r.startswith("| ") and "fault" not in r}
    # columns: BPFO, BPFI, BPFI -+ f_r, 2 BSF, 2 BSF -+ FTF
    assert rows["outer_race"][0] > 15 and max(rows["outer_race"][1:]) < 6
    assert min(rows["inner_race"][1:4]) > 12 and rows["inner_race"][0] < 6
    assert min(rows["ball"][4:]) > 10 and max(rows["ball"][:2]) < 6
    assert rows["multiple"][0] > 12 and rows["multiple"][1] > 12
    assert "inner_race: BPFO" in capsys.readouterr().out
