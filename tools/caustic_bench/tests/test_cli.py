"""tools/bench's command line: usage errors, and the exit status of a whole run with the programs
stubbed out (run_scene returns synthetic results), after every output is written."""

import csv
import os
import subprocess
import sys

import pytest

from caustic_bench import cli
from synthetic import fog_scene, full_scene

BENCH = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "bench")


def bench(*args):
    return subprocess.run([sys.executable, BENCH, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_help():
    p = bench("--help")
    assert p.returncode == 0 and p.stdout.startswith("usage: tools/bench")
    assert "tools/bench: run time against error, caustic-bake against a photon baseline." in p.stdout


@pytest.mark.parametrize("args", [["--repeats", "0"], ["--size", "huge"], ["--no-such-option"]])
def test_usage_errors_exit_2(args):
    assert bench(*args).returncode == 2


def test_missing_programs_exit_2(tmp_path):
    p = bench("--size", "smoke", "--bin", str(tmp_path / "nobuild"), "--out", str(tmp_path / "out"))
    assert p.returncode == 2
    assert "caustic-bake is missing" in p.stderr
    assert not (tmp_path / "out" / "bench.csv").exists()


class FakePrograms:
    def __init__(self, build_dir, threads):
        pass


def run_main(monkeypatch, tmp_path, size, scenes, results):
    by_name = {r.name: r for r in results}
    monkeypatch.setattr(cli, "Programs", FakePrograms)
    monkeypatch.setattr(cli, "run_scene", lambda progs, name, src, size, repeats, work: by_name[name])
    out, docs = tmp_path / "out", tmp_path / "docs"
    status = cli.main(["--size", size, "--scenes", ",".join(scenes), "--out", str(out), "--docs", str(docs)])
    for f in ["bench.csv", "bench_runs.csv"] + [s + ".png" for s in scenes]:
        assert (out / f).stat().st_size > 0, f
    md = (docs / "benchmarks.md").read_text()
    return status, md, list(csv.DictReader(open(out / "bench.csv")))


def test_run_meeting_the_goals_exits_0(monkeypatch, tmp_path):
    status, md, rows = run_main(monkeypatch, tmp_path, "full", ["glass_sphere", "ring"],
                                [full_scene("glass_sphere", 6.0), full_scene("ring", 8.0)])
    assert status == 0
    assert "* ring, rel_l1 1%: uniform / adaptive = 8, goal >= 5: met" in md
    assert {r["scene"] for r in rows} == {"glass_sphere", "ring"}


def test_unmet_beam_goal_exits_3_after_writing_the_report(monkeypatch, tmp_path, capsys):
    status, md, _ = run_main(monkeypatch, tmp_path, "full", ["glass_sphere", "ring"],
                             [full_scene("glass_sphere", 6.0), full_scene("ring", 3.0)])
    assert status == 3
    assert "* ring, rel_l1 1%: uniform / adaptive = 3, goal >= 5: **UNMET**" in md
    assert "FAIL: ring: adaptive against uniform light image" in capsys.readouterr().err


def test_failed_cross_check_exits_1_over_an_unmet_goal(monkeypatch, tmp_path, capsys):
    bad = full_scene("ring", 3.0, checks=[("photons N=1e8", 0.2)])
    status, md, _ = run_main(monkeypatch, tmp_path, "full", ["ring"], [bad])
    assert status == 1
    assert "| **FAIL** |" in md
    err = capsys.readouterr().err
    assert "FAIL: ring: reference cross-check photons N=1e8" in err and "adaptive against uniform" not in err


def test_unmet_speed_goal_exits_4(monkeypatch, tmp_path):
    status, md, _ = run_main(monkeypatch, tmp_path, "fog", ["glass_sphere_fog"], [fog_scene(photon_factor=8.0)])
    assert status == 4
    assert "* glass_sphere_fog, rel_l1 1%: photons / baker = 8, goal >= 10: **UNMET**" in md
    status, md, _ = run_main(monkeypatch, tmp_path, "fog", ["glass_sphere_fog"], [fog_scene(photon_factor=12.0)])
    assert status == 0
