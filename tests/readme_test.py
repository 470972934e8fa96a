#!/usr/bin/python3
"""Issue "Hardening" 6: every command in the READMEs runs, so they cannot rot.

usage: readme_test.py SOURCE_DIR BINARY_DIR

Conventions in README.md, studies/slurm/README.md and benchmarks/README.md:

* A fenced block tagged `sh` holds commands. Each line (a trailing backslash
  continues it; a leading `$ ` or `host$ ` prompt is dropped) is run with bash
  in a scratch directory that has `build/` (this build), `studies/` and
  `scripts/` of the checkout. A trailing comment `# exit N` states the
  expected exit status (default 0). `sbatch` is a stand-in that runs the job
  array's tasks one after the other and then the jobs that depend on them.
* A fenced block tagged `console` is a transcript: `$ ` lines are commands
  (run as above), the lines after them their expected output (stdout and
  stderr). A block preceded by `<!-- output of: CMD -->` is CMD's output.
  Expected lines must appear in the actual output in order; `...` skips;
  timings (`12.3 s wall`, `4.6 ms CPU`) are not compared.
* `make TARGET` lines are not run here (this test runs inside `make test`):
  each target must be run by `.ci/run` instead.
* A fenced block tagged `python` is run by /usr/bin/python3 in the scratch
  directory with PYTHONPATH=build/python (README "From Python"): it must
  exit 0; its own asserts are its checks.
* A block preceded by `<!-- file: PATH -->` must equal that file.
* The `out of N` in README.md's `make test` summary must be this build's test count.
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile

SRC, BIN = (os.path.abspath(a) for a in sys.argv[1:3])
READMES = ["README.md", "studies/slurm/README.md", "benchmarks/README.md"]
failures = []
ran = 0


def fail(where, msg):
    failures.append(f"{where}: {msg}")


def blocks(text):
    """(info, body lines, preceding comment or '', line number) of each fenced block."""
    lines = text.split("\n")
    i, out = 0, []
    while i < len(lines):
        m = re.match(r"^\s*```(\w*)\s*$", lines[i])
        if not m:
            i += 1
            continue
        info, start = m.group(1), i
        j = i + 1
        while j < len(lines) and not re.match(r"^\s*```\s*$", lines[j]):
            j += 1
        k = start - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        note = lines[k].strip() if k >= 0 and lines[k].strip().startswith("<!--") else ""
        indent = len(lines[start]) - len(lines[start].lstrip())
        out.append((info, [l[indent:] for l in lines[start + 1 : j]], note, start + 1))
        i = j + 1
    return out


def join_continued(lines):
    out, cur = [], ""
    for l in lines:
        if l.rstrip().endswith("\\"):
            cur += l.rstrip()[:-1] + " "
        else:
            out.append(cur + l)
            cur = ""
    return out


PROMPT = re.compile(r"^(\w*)\$ ")


def split_comment(cmd):
    """Command and its trailing comment (outside quotes)."""
    q = None
    for i, c in enumerate(cmd):
        if q:
            q = None if c == q else q
        elif c in "'\"":
            q = c
        elif c == "#" and (i == 0 or cmd[i - 1].isspace()):
            return cmd[:i].rstrip(), cmd[i + 1 :].strip()
    return cmd.rstrip(), ""


def normalize(s):
    s = re.sub(r"\d+(\.\d+)? s wall", "<t> s wall", s)
    s = re.sub(r"\d+(\.\d+)? ms CPU", "<t> ms CPU", s)
    return s.rstrip()


def make_scratch():
    d = tempfile.mkdtemp(prefix="readme_")
    os.symlink(BIN, os.path.join(d, "build"))
    for sub in ("studies", "scripts"):
        os.symlink(os.path.join(SRC, sub), os.path.join(d, sub))
    bindir = os.path.join(d, ".bin")
    os.mkdir(bindir)
    sbatch = os.path.join(bindir, "sbatch")
    with open(sbatch, "w") as f:
        f.write(SBATCH)
    os.chmod(sbatch, 0o755)
    return d


# A stand-in for SLURM's sbatch: an array runs its tasks in order, then the
# jobs submitted with --dependency (queued in $SBATCH_QUEUE) run.
SBATCH = r"""#!/usr/bin/python3
import os, re, subprocess, sys
args = sys.argv[1:]
opts, rest = {}, []
while args:
    a = args.pop(0)
    if a.startswith("--") and not rest:
        k, _, v = a[2:].partition("=")
        opts[k] = v
    else:
        rest.append(a)
queue = os.environ["SBATCH_QUEUE"]
if "dependency" in opts:
    with open(queue, "a") as f:
        f.write(opts["wrap"] + "\n")
    sys.exit(0)
if "wrap" in opts:
    sys.exit(subprocess.call(["bash", "-c", opts["wrap"]]))
lo, hi = (int(x) for x in opts["array"].split("-"))
for i in range(lo, hi + 1):
    env = dict(os.environ, SLURM_ARRAY_TASK_ID=str(i), SLURM_ARRAY_TASK_COUNT=str(hi - lo + 1),
               SLURM_ARRAY_JOB_ID="1", SLURM_CPUS_PER_TASK="1")
    if subprocess.call(["bash"] + rest, env=env) != 0:
        sys.exit("sbatch stand-in: task %d failed" % i)
if os.path.exists(queue):
    for cmd in open(queue).read().splitlines():
        if subprocess.call(["bash", "-c", cmd]) != 0:
            sys.exit("sbatch stand-in: dependent job failed: " + cmd)
    os.remove(queue)
"""


def run(cmd, scratch, where, expect=0):
    global ran
    env = dict(os.environ)
    env["PATH"] = os.path.join(scratch, ".bin") + ":" + env["PATH"]
    env["SBATCH_QUEUE"] = os.path.join(scratch, ".sbatch_queue")
    p = subprocess.run(["bash", "-c", cmd], cwd=scratch, env=env, stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True, timeout=900)
    ran += 1
    if p.returncode != expect:
        fail(where, f"`{cmd}` exited {p.returncode}, expected {expect}:\n{p.stdout[-2000:]}")
    return p.stdout


def compare(expected, actual, where, cmd):
    act = [normalize(l) for l in actual.split("\n")]
    pos = 0
    for e in expected:
        if e.strip() == "...":
            continue
        e = normalize(e)
        try:
            pos = act.index(e, pos) + 1
        except ValueError:
            fail(where, f"output of `{cmd}` lacks the line\n  {e}\nactual output:\n" +
                 "\n".join(act[:40]))
            return


def ci_targets():
    text = open(os.path.join(SRC, ".ci/run")).read()
    return set(re.findall(r"^\s*(?:stage\s+)?make\s+([\w-]+)", text, re.M))


def main():
    ci = ci_targets()
    for readme in READMES:
        text = open(os.path.join(SRC, readme)).read()
        scratch = make_scratch()
        for info, body, note, line in blocks(text):
            where = f"{readme}:{line}"
            if note.startswith("<!-- file:"):
                path = note[len("<!-- file:") : -3].strip()
                want = open(os.path.join(SRC, path)).read().rstrip("\n")
                if "\n".join(body).rstrip("\n") != want:
                    fail(where, f"block differs from {path}")
                continue
            if info == "sh":
                for l in join_continued(body):
                    l = PROMPT.sub("", l.strip(), count=1)
                    cmd, comment = split_comment(l)
                    if not cmd:
                        continue
                    m = re.match(r"^make\s+([\w-]+)", cmd)
                    if m:
                        if m.group(1) not in ci:
                            fail(where, f"`{cmd}` is neither run here nor by .ci/run")
                        continue
                    m = re.search(r"\bexit (\d+)", comment)
                    run(cmd, scratch, where, int(m.group(1)) if m else 0)
            elif info == "python":
                global ran
                env = dict(os.environ, PYTHONPATH=os.path.join(BIN, "python"))
                p = subprocess.run(["/usr/bin/python3", "-"], input="\n".join(body), cwd=scratch,
                                   env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                   text=True, timeout=900)
                ran += 1
                if p.returncode != 0:
                    fail(where, f"python block exited {p.returncode}:\n{p.stdout[-3000:]}")
            elif info == "console":
                cmd, expected, chunks = None, [], []
                if note.startswith("<!-- output of:"):
                    cmd = note[len("<!-- output of:") : -3].strip()
                for l in body:
                    if PROMPT.match(l):
                        if cmd is not None:
                            chunks.append((cmd, expected))
                        cmd, expected = PROMPT.sub("", l, count=1), []
                    else:
                        expected.append(l)
                if cmd is not None:
                    chunks.append((cmd, expected))
                for c, exp in chunks:
                    c, comment = split_comment(c)
                    m = re.search(r"\bexit (\d+)", comment)
                    out = run(c, scratch, where, int(m.group(1)) if m else 0)
                    compare(exp, out, where, c)
        shutil.rmtree(scratch, ignore_errors=True)
    # The test count quoted for `make test`.
    n = re.search(r"out of (\d+)", open(os.path.join(SRC, "README.md")).read())
    total = re.search(r"Total Tests: (\d+)",
                      subprocess.run(["ctest", "-N"], cwd=BIN, stdout=subprocess.PIPE,
                                     text=True).stdout)
    if not n or not total or n.group(1) != total.group(1):
        fail("README.md", f"quotes {n and n.group(1)} tests; this build has "
             f"{total and total.group(1)}")
    print(f"readme_test: {ran} commands run from {len(READMES)} READMEs, "
          f"{len(failures)} failures")
    for f in failures:
        print("FAIL", f)
    return 1 if failures or ran < 10 else 0


if __name__ == "__main__":
    sys.exit(main())
