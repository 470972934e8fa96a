"""The command line's conventions (docs/INTERFACE.md 2, issue 24 point 5):
every command's --help in one layout with shortest defaults and examples
that work, --quiet with one meaning, replay's exit statuses documented, and
the non-terminal progress log (--progress-every)."""

import os
import re
import shlex
import subprocess

import pytest

# In the order of `slipbench --help`: a later command's examples use the
# files an earlier one's made (default.h5 from run, part0/1.h5 for merge).
COMMANDS = ["simulate", "run", "replay", "report", "merge", "falsify", "estimate", "worker",
            "boundary", "plot"]

OPTION = re.compile(r"^  (-\w \[ )?--[a-z][\w-]*( \])?( arg( \(=[^)]*\))?)?( +\S.*)?$")


def helps(cli):
    out = {}
    for c in COMMANDS:
        p = cli(c, "--help")
        assert p.returncode == 0, (c, p.stderr)
        out[c] = p.stdout
    return out


def examples(text):
    lines = text.splitlines()
    at = lines.index("examples:")
    ex = []
    for line in lines[at + 1:]:
        if not line.startswith("  slipbench "):
            break
        ex.append(line.strip())
    return ex


@pytest.fixture(scope="module")
def help_texts(cli):
    return helps(cli)


def test_one_help_style(help_texts):
    quiet = set()
    for c, text in help_texts.items():
        lines = text.splitlines()
        assert lines[0].startswith(f"usage: slipbench {c} "), (c, lines[0])
        head = lines.index(f"{c} options:")
        end = lines.index("examples:")
        assert examples(text) and text.endswith(examples(text)[-1] + "\n"), c  # help ends with them
        assert lines[end - 1] == "", c
        stop = lines.index("", head)  # the options end at the first blank line
        options = []  # one entry an option, its wrapped description joined
        for l in lines[head + 1:stop]:
            if l.startswith("     "):
                options[-1] += " " + l.strip()
            else:
                options.append(l)
        assert options[0].startswith("  -h [ --help ]"), (c, options[0])
        for l in options:
            assert OPTION.match(l), (c, l)
        q = [l for l in options if l.startswith("  -q [ --quiet ]")]
        assert len(q) == 1, c
        quiet.add(" ".join(q[0].split("]", 1)[1].split()))
        assert 1 <= len(examples(text)) <= 3, c
    # --quiet: one meaning, so one description, on every command.
    assert len(quiet) == 1, quiet


def test_defaults_are_the_shortest_text(help_texts):
    seen = 0
    for c, text in help_texts.items():
        for v in re.findall(r"\(=([^)]*)\)", text):
            try:
                x = float(v)
            except ValueError:
                continue  # a word: envelope_ratio, cmaes, ...
            seen += 1
            assert float(v) == x
            if not re.fullmatch(r"-?\d+", v):
                # Python's repr is the shortest text that reads back as x.
                assert v == repr(x), (c, v, repr(x))
    assert seen >= 6
    # The example: 0.1 was printed 0.10000000000000001.
    assert "--p0 arg (=0.1)" in help_texts["estimate"]
    assert "--tol arg (=0.02)" in help_texts["boundary"]


def test_every_help_example_works(help_texts, cli, root, tmp_path):
    """Runs every example of every --help, in a scratch directory where
    `studies` is the checkout's: an example that stops working fails here."""
    os.symlink(root / "studies", tmp_path / "studies")
    ran = 0
    for c in COMMANDS:
        for ex in examples(help_texts[c]):
            args = shlex.split(ex)
            assert args[:2] == ["slipbench", c], ex
            p = cli(*args[1:], check=False, cwd=tmp_path)
            # 0, or 1: the work was done and a result is not ok (a study
            # with runs not ok is a study result).
            assert p.returncode in (0, 1), f"{ex}: exit {p.returncode}\n{p.stderr}"
            if "--out" in args:
                assert (tmp_path / args[args.index("--out") + 1]).exists(), ex
            ran += 1
    assert ran >= len(COMMANDS)
    assert (tmp_path / "figures" / "index.html").exists()


def test_replay_help_states_exit_statuses(help_texts):
    text = help_texts["replay"]
    assert "exit status:" in text
    for code in ("0", "1", "5"):
        assert re.search(rf"^  {code}  \w", text, re.M), code


def test_quiet_keeps_the_result(cli, tmp_path):
    """--quiet drops no result: simulate still prints its record."""
    p = cli("simulate", "--out", tmp_path / "t.h5", "--quiet")
    assert p.returncode == 0, p.stderr
    assert "outcome     ok" in p.stdout
    assert p.stderr == ""


def progress_lines(stderr):
    return [l for l in stderr.splitlines() if l.startswith("progress: ")]


def test_progress_every_in_a_pipe(cli, tmp_path):
    """stderr a pipe: a whole line every --progress-every seconds."""
    args = ("run", "--runs", 40, "--threads", 1, "--out", tmp_path / "p.h5", "--force")
    p = cli(*args, "--progress-every", 0.2)
    lines = progress_lines(p.stderr)
    assert "\r" not in p.stderr
    wall = float(re.search(r"([\d.]+) s wall", p.stdout).group(1))
    if wall > 1.0:  # the first finished run after 0.2 s prints one
        assert lines, p.stderr
    # At most one per 0.2 s of the run (plus slack for the loaded machine's clock).
    assert len(lines) <= wall / 0.2 + 2, lines
    for l in lines:
        assert re.fullmatch(r"progress: \d+/40 runs   \d+ failed   [\d.]+ runs/s   ETA \d+ s"
                            r"   \d+ s elapsed", l), l
    done = [int(re.match(r"progress: (\d+)/", l).group(1)) for l in lines]
    assert done == sorted(done)
    # --quiet silences it; 0 means never.
    q = cli(*args, "--progress-every", 0.2, "--quiet")
    assert progress_lines(q.stderr) == []
    assert "slipbench run:" in q.stdout  # the result is still printed
    n = cli(*args, "--progress-every", 0)
    assert progress_lines(n.stderr) == []


def test_progress_every_refuses_bad_values(cli, tmp_path):
    for v in ("-1", "inf", "nan", "soon"):
        p = cli("run", "--runs", 2, "--out", tmp_path / "b.h5", "--progress-every", v,
                check=False)
        assert p.returncode == 2, (v, p.stderr)
        assert len(p.stderr.strip().splitlines()) == 1, p.stderr
        assert "--progress-every" in p.stderr or "progress-every" in p.stderr, p.stderr
        assert not (tmp_path / "b.h5").exists()


def test_version(cli, root):
    """--version prints the project's version, as CMakeLists.txt states it
    and CHANGELOG.md's newest entry names."""
    cmake = (root / "CMakeLists.txt").read_text()
    version = re.search(r"project\(slipbench VERSION (\d+\.\d+\.\d+)", cmake).group(1)
    p = cli("--version")
    assert p.stdout == f"slipbench {version}\n"
    changelog = (root / "CHANGELOG.md").read_text()
    assert re.search(r"^## (\d+\.\d+\.\d+)", changelog, re.M).group(1) == version
