"""The ``bento`` command's conventions (in-process, nothing started): ``--help`` lists one
verb per line, ``--version``, ``bento bench --help`` lists the other benchmarks, and a usage
error in any verb or benchmark is one line on stderr with exit code 2."""
from __future__ import annotations

import importlib
import re

import pytest

from bento_control.cli import main as cli

#: each verb and benchmark with a first argument that is a usage error
USAGE = {**{v: [v, "--nosuchflag"] for v in cli.VERBS if v not in ("topic", "node", "study")},
         "topic": ["topic", "list", "--nosuchflag"], "node": ["node", "list", "--nosuchflag"],
         "study": ["study", "run", "--nosuchflag"],
         **{f"bench {b}": ["bench", b, "--nosuchflag"] for b in cli.BENCHES}}


def run_verb(argv: list[str]) -> int:
    """What ``bento ARGV`` runs, without ``cli.main``'s process-wide set-up."""
    verb, rest = argv[0], argv[1:]
    if verb == "bench" and rest[:1] and rest[0] in cli.BENCHES:
        return importlib.import_module(cli.BENCHES[rest[0]][0]).main(rest[1:])
    module = importlib.import_module(cli.VERBS[verb][0])
    return getattr(module, f"{verb}_main", module.main)(rest)


def test_help_lists_one_verb_per_line_with_its_purpose(capsys):
    with pytest.raises(SystemExit) as stop:
        cli.make_parser().parse_args(["--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    for verb, (_, purpose) in cli.VERBS.items():
        assert re.search(rf"^  {verb} +{re.escape(purpose)}$", out, re.M), verb
    assert all(len(line) <= 100 for line in out.splitlines())


def test_version(capsys):
    from importlib.metadata import version
    with pytest.raises(SystemExit) as stop:
        cli.make_parser().parse_args(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out == f"bento_switching {version('bento_switching')}\n"


def test_bench_help_lists_the_other_benchmarks():
    text = cli.bench_help()
    for bench, (_, purpose) in cli.BENCHES.items():
        assert re.search(rf"^  {bench} +{re.escape(purpose)}$", text, re.M), bench


@pytest.mark.parametrize("name", USAGE)
def test_a_usage_error_is_one_line_and_exit_2(name, capsys):
    try:
        code = run_verb(USAGE[name])  # topic, node: the code returned
    except SystemExit as stop:
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bento ") and "error" in err[0], err


def test_results_as_a_file_carry_the_command_commit_configs_machine_and_date(
        tmp_path, monkeypatch, capsys):
    import json
    import os

    from bento_control.bench import tick
    path = tmp_path / "out" / "tick.json"
    argv = ["--ticks", "40", "--dense-ticks", "1", "--json", "--results", str(path)]
    monkeypatch.setattr("sys.argv", ["/somewhere/bin/bento", "bench", *argv])
    assert tick.main(argv) == 0
    printed = json.loads(capsys.readouterr().out)
    doc = json.loads(path.read_text())
    assert doc["result"] == printed and doc["command"] == "bento bench " + " ".join(argv)
    assert {"version", "git_commit", "git_dirty", "config", "machine", "date"} <= set(doc)
    assert {c["path"].rsplit("/", 1)[-1] for c in doc["config"]} >= {"paper.yaml", "input.yaml"}
    assert all(len(c["sha256"]) == 64 for c in doc["config"])
    assert doc["machine"]["cores"] == os.cpu_count() and doc["date"].endswith("+00:00")
