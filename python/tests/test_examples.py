"""The examples run, and tangle scores the example external pipeline like a built-in one."""
import json
import os
import re
import shlex
import sys

import pytest

from conftest import EXAMPLES, SOURCE_DIR, run_python, run_tangle

# Measured on 2026-12-18 (docs/external_pipelines.md, Measurements): on the bench's scenes
# with 1, 2 and 3 tubes (one each) my_pipeline finds 0, 2 and 1 correct tubes (3 of 6) and
# one partial. The floor leaves one tube of margin.
MIN_CORRECT_OF_6 = 2


def test_generate_and_score_prints_a_table():
    r = run_python(os.path.join(EXAMPLES, "generate_and_score.py"), "paper_bin_2", "3")
    assert r.returncode == 0, r.stderr
    rows = {line.split()[0]: line.split() for line in r.stdout.splitlines()[2:]}
    assert set(rows) == {"organized", "paper"}
    assert int(rows["organized"][1]) >= 1  # correct tubes of 2


def pipeline_cmd(name, command):
    return "%s=%s" % (name, command)


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    script = os.path.join(EXAMPLES, "my_pipeline.py")
    failing = tmp_path_factory.mktemp("progs") / "fail.py"
    failing.write_text("import sys\nprint('my_detector: no GPU found', file=sys.stderr)\nsys.exit(3)\n")
    malformed = failing.with_name("malformed.py")
    malformed.write_text("import json, sys\njson.dump({'format_version': 1, 'tubes': "
                         "[{'cylinders': [{'radius_m': -1, 'end0': [0, 0, 1], 'end1': [0, 1, 1]}]}]},"
                         " open(sys.argv[2], 'w'))\n")
    py = shlex.quote(sys.executable)
    r = run_tangle("bench", "--scenes", "1", "--max-tubes", "3", "--repeats", "1", "-o", out,
                   "--cmd-timeout", "120",
                   "--pipeline-cmd", pipeline_cmd("mine", "%s %s {cloud} {out}" % (py, shlex.quote(script))),
                   "--pipeline-cmd", pipeline_cmd("crash", "%s %s {cloud} {out}" % (py, failing)),
                   "--pipeline-cmd", pipeline_cmd("bad", "%s %s {cloud} {out}" % (py, malformed)),
                   check=False)
    return r, out


def test_bench_scores_the_example_pipeline_with_the_papers_tables(bench):
    r, out = bench
    assert r.returncode == 0, r.stderr
    md = (out / "bench.md").read_text()
    section = md.split("## Pipeline `mine`")[1].split("## Pipeline")[0]
    assert "Table 1: time per phase" in section and "Table 2: accuracy" in section
    assert "### Failures of `mine`: 0 of 3 scenes" in section
    table2 = section.split("Table 2")[1].split("###")[0]
    rows = [l for l in table2.splitlines() if re.match(r"\| \d+ \|", l)]
    assert [int(l.split("|")[1]) for l in rows] == [1, 2, 3]
    scenes = (out / "bench_mine_scenes.csv").read_text().splitlines()
    header = scenes[0].split(",")
    correct = sum(int(l.split(",")[header.index("correct")]) for l in scenes[1:])
    assert correct >= MIN_CORRECT_OF_6, scenes  # of 1 + 2 + 3 tubes
    print(section)


def test_failing_programs_are_reported_per_scene_not_fatal(bench):
    r, out = bench
    md = (out / "bench.md").read_text()
    crash = md.split("### Failures of `crash`")[1].split("##")[0]
    assert crash.startswith(": 3 of 3 scenes") and "exited with status 3" in crash
    assert "my_detector: no GPU found" in crash  # its stderr, kept in the report
    assert "my_detector: no GPU found" in (out / "bench_crash_stderr.txt").read_text()
    bad = md.split("### Failures of `bad`")[1].split("##")[0]
    assert bad.startswith(": 3 of 3 scenes") and "radius_m" in bad
    # a failed scene is scored as an empty result: everything missed
    rows = [l.split(",") for l in (out / "bench_crash_scenes.csv").read_text().splitlines()]
    assert all(row[rows[0].index("correct")] == "0" for row in rows[1:])


def test_a_hung_program_is_killed_at_the_timeout(tmp_path):
    r = run_tangle("bench", "--scenes", "1", "--max-tubes", "1", "--repeats", "1", "-o", tmp_path,
                   "--cmd-timeout", "1", "--pipeline-cmd", "slow=sleep 60; true {cloud} {out}")
    slow = (tmp_path / "bench.md").read_text().split("### Failures of `slow`")[1]
    assert slow.startswith(": 1 of 1 scenes") and "timed out after 1 s" in slow


def test_perceive_cmd_writes_validated_tubes(cli_scene_dir, tmp_path):
    script = os.path.join(EXAMPLES, "my_pipeline.py")
    out = tmp_path / "tubes.json"
    run_tangle("perceive", cli_scene_dir, "--cmd",
               "%s %s {cloud} {out}" % (shlex.quote(sys.executable), shlex.quote(script)), "-o", out, "-q")
    doc = json.loads(out.read_text())
    assert doc["point_indices_refer_to"] == "organized_pixels"  # mapped back from the PLY's vertices
    assert doc["tubes"] and doc["params"]["command"].endswith("{cloud} {out}")
    run_tangle("evaluate", cli_scene_dir, "--tubes", out, "-o", tmp_path / "m.json", "-q")
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["point_indices_used"] is True and m["correct_count"] >= 1


def test_perceive_cmd_failures_exit_with_the_programs_stderr(cli_scene_dir, tmp_path):
    r = run_tangle("perceive", cli_scene_dir, "--cmd", "echo oops >&2; exit 4; {cloud} {out}",
                   "-o", tmp_path / "t.json", check=False)
    assert r.returncode == 1 and "exited with status 4" in r.stderr and "oops" in r.stderr
    r = run_tangle("perceive", cli_scene_dir, "--cmd", "echo '{}' > {out}; true {cloud}",
                   "-o", tmp_path / "t.json", check=False)
    assert r.returncode == 2 and "format_version" in r.stderr
    r = run_tangle("perceive", cli_scene_dir, "--cmd", "sleep 20; true {cloud} {out}", "--timeout", "0.5",
                   "-o", tmp_path / "t.json", check=False)
    assert r.returncode == 1 and "timed out" in r.stderr
    r = run_tangle("perceive", cli_scene_dir, "--cmd", "cat", "-o", tmp_path / "t.json", check=False)
    assert r.returncode == 2 and "{cloud} and {out}" in r.stderr
    assert not (tmp_path / "t.json").exists()


def test_leao_bench_scores_external_programs_too(tmp_path):
    # The dataset is read from ../shared, as by the C++ Leão tests (README, "Data and citations").
    source = os.path.join(SOURCE_DIR, "..", "shared", "datasets", "leao2022", "A3", "1.txt")
    assert os.path.exists(source), "the Leão 2022 dataset is missing: " + source
    root = tmp_path / "leao" / "A3"
    root.mkdir(parents=True)
    os.symlink(os.path.abspath(source), root / "1.txt")
    script = os.path.join(EXAMPLES, "my_pipeline.py")
    run_tangle("bench", "--leao", tmp_path / "leao", "--sensor", "leao2022-gazebo", "--repeats", "1",
               "-o", tmp_path / "out", "--pipeline-cmd",
               "mine=%s %s {cloud} {out}" % (shlex.quote(sys.executable), shlex.quote(script)),
               "--pipeline-cmd", "crash=exit 7; {cloud} {out}")
    md = (tmp_path / "out" / "bench_leao.md").read_text()
    assert "## Pipeline `mine`, sensor `leao2022-gazebo`" in md
    assert re.search(r"\| A3 \| 1 \| [0-9.]+ \| \d+ \|", md)
    assert "### Failures of `crash_leao2022-gazebo`: 1 of 1 scenes" in md
    assert "exited with status 7" in md
