#!/usr/bin/env python3
"""The docs name only what exists (issue 51, item 5): every `slampost` command of README.md and
docs/*.md, in a fenced block or inline, is checked against the CLI it documents.

- A complete command (a fenced line without placeholders) is parsed by the real CLI with
  SLAMPOST_CHECK_ARGS=1 (apps/slampost/main.cpp: every subcommand, option, choice and range
  checked, no file read): it must parse (exit 0).
- A synopsis or fragment (`[--x]`, `...`, MAP, inline code): its subcommand exists and each of its
  --options is one of that subcommand's (from its --help).
- A synopsis block (a fenced block whose command has `[`) lists every option of its command's
  --help but -h, -q, --json and --threads (PIPELINE.md's `process`, SWEEP.md's, MESH.md's).
- PIPELINE.md's numbered stage list counts 1, 2, 3 ... and its "every stage type once" YAML
  holds every stage of the registry, and runs: `process --config` on a small generated map.
- README's demo table holds the figures `scripts/demo` gives today (its `process` on the
  simulated fr2-desk seed 1, rerun here), to its printed digits. Not under the sanitizers
  (ASAN_OPTIONS set): there the demo's run is slow and its figures are the Release build's.

usage: docs_commands_test.py SLAMPOST_CLI SOURCE_DIR WORK_DIR"""
import glob
import os
import re
import shlex
import shutil
import subprocess
import sys

cli, src, work = os.path.abspath(sys.argv[1]), sys.argv[2], sys.argv[3]
failures = []
help_cache = {}


def fail(where, what):
    failures.append(f"{where}: {what}")


def run(args, env=None, cwd=None):
    e = dict(os.environ)
    e.update(env or {})
    p = subprocess.run([cli] + args, capture_output=True, text=True, env=e, cwd=cwd)
    return p.returncode, p.stdout + p.stderr


def options_of(path):
    """The option groups (each option with its aliases) a subcommand path, e.g. ('filter',
    'radius'), takes, from its --help; None when it is no command."""
    if path not in help_cache:
        code, out = run(list(path) + ["--help"])
        groups = []
        for m in re.finditer(r"(?m)^\s+(-[\w,-]+)", out):
            names = [n for n in m.group(1).split(",") if n.startswith("-")]
            if names:
                groups.append(frozenset(names))
        help_cache[path] = None if code != 0 else groups
    return help_cache[path]


def subcommand_path(tokens):
    """('process',) or ('filter', 'radius') from the tokens after `slampost`."""
    if not tokens or tokens[0].startswith("-"):
        return ()
    if tokens[0] == "filter" and len(tokens) > 1 and not tokens[1].startswith("-"):
        return ("filter", tokens[1])
    return (tokens[0],)


def commands():
    """(file:line, text, fenced, the fenced block's number) of every slampost command in the
    docs."""
    out = []
    for f in ["README.md"] + sorted(glob.glob(os.path.join("docs", "*.md"))):
        lines = open(os.path.join(src, f), encoding="utf-8").read().split("\n")
        fence, lang, block = False, "", 0
        i = 0
        while i < len(lines):
            line = lines[i]
            m = re.match(r"^\s*```(\w*)", line)
            if m:
                fence, lang = (not fence), m.group(1)
                block += 1
                i += 1
                continue
            where = f"{f}:{i + 1}"
            if fence and lang in ("", "sh", "bash", "console", "shell"):
                text = line.strip()
                while text.endswith("\\") and i + 1 < len(lines):
                    i += 1
                    text = text[:-1] + " " + lines[i].strip()
                # a synopsis continues on indented lines that start with [ (PIPELINE.md's usage)
                while i + 1 < len(lines) and re.match(r"^\s+\[", lines[i + 1]):
                    i += 1
                    text += " " + lines[i].strip()
                text = re.sub(r"^\$ ", "", text)
                # a synopsis's | separates alternatives, a command line's | and && commands
                parts = [text] if "[" in text else re.split(r"\s*(?:&&|;|\|)\s*", text)
                for part in parts:
                    part = re.sub(r"^mpirun -np \S+ ", "", part.strip())
                    if part.startswith("slampost "):
                        out.append((where, part, True, block))
            elif not fence:
                for m in re.finditer(r"`(slampost [^`]+)`", line):
                    out.append((where, m.group(1), False, 0))
            i += 1
    return out


def check_commands():
    placeholder = re.compile(r"\[|\.\.\.|<|\b[A-Z][A-Z_]{1,}\b(?![.\w])|\$")
    always = {"-h", "--help", "-q", "--quiet", "--json", "--threads"}
    n_parsed = n_checked = 0
    synopses = {}  # (file, block, path) -> (where, the options its lines name)
    for where, text, fenced, block in commands():
        try:
            tokens = shlex.split(text, comments=True)[1:]
        except ValueError as e:
            fail(where, f"cannot split {text!r}: {e}")
            continue
        path = subcommand_path(tokens)
        if not path:
            continue  # `slampost --version`, `slampost <command>`
        groups = options_of(path)
        if groups is None:
            fail(where, f"`slampost {' '.join(path)}` is no command: {text}")
            continue
        known = set().union(*groups) | always
        words = [t.split("=")[0].strip("[]") for t in tokens if re.match(r"^\[?-[a-z-]", t)]
        for w in words:
            if w not in known:
                fail(where, f"`slampost {' '.join(path)}` has no option {w}: {text}")
        if fenced and not placeholder.search(text.split("#")[0]):
            code, out = run(tokens, env={"SLAMPOST_CHECK_ARGS": "1"})
            n_parsed += 1
            if code != 0:
                fail(where, f"does not parse (exit {code}): {text}\n    {out.strip()}")
        else:
            n_checked += 1
        if fenced and "[" in text:  # a synopsis: its block names every option
            key = (where.split(":")[0], block, path)
            w0, named = synopses.get(key, (where, set()))
            synopses[key] = (w0, named | set(words))
    for (_, _, path), (where, named) in sorted(synopses.items()):
        for g in options_of(path):
            if not (g & named) and not (g & always):
                fail(where, f"the synopsis of `slampost {' '.join(path)}` lacks {sorted(g)[-1]}")
    return n_parsed, n_checked


def check_pipeline_md():
    text = open(os.path.join(src, "docs", "PIPELINE.md"), encoding="utf-8").read()
    head = text[: text.index("\n## ")]
    numbers = [int(n) for n in re.findall(r"(?m)^(\d+)\. \*\*", head)]
    if numbers != list(range(1, len(numbers) + 1)):
        fail("docs/PIPELINE.md", f"the stage list counts {numbers}")
    at = text.index("every stage type once")
    block = re.search(r"```yaml\n(.*?)```", text[at:], re.S).group(1)
    code, out = run(["filter", "--help"])
    filters = re.findall(r"(?m)^  ([a-z][\w-]+)\s{2,}", out.split("Subcommands:")[1]) if "Subcommands:" in out else []
    code, out = run(["upsample", "--help"])
    m = re.search(r"--method TEXT:\{([^}]*)\}", out)
    upsamplers = [u for u in m.group(1).split(",") if u != "none"] if m else []
    if not filters or not upsamplers:
        fail("docs/PIPELINE.md", "cannot list the registry's stages from filter/upsample --help")
    for s in filters + upsamplers:
        if not re.search(r"(?m)^\s+- " + re.escape(s) + r":", block):
            fail("docs/PIPELINE.md", f"the 'every stage type once' YAML lacks `{s}`")
    # Each entry runs, as a chain of its own, on a small simulated map (its keyframes and labels).
    d = os.path.join(work, "yaml")
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    code, out = run(["simulate", "--preset", "fr2-desk", "--keyframes", "30", "--features", "300",
                     "--out", "sim", "-q"], cwd=d)
    if code != 0:
        fail("docs/PIPELINE.md", f"cannot simulate a map for its YAML (exit {code}): {out.strip()}")
        return
    head, chain = block.split("chain:", 1)
    entries = re.split(r"(?m)^(?=  - )", chain)
    for e in entries:
        if not e.startswith("  - "):
            continue
        name = re.match(r"  - ([\w-]+)", e).group(1)
        open(os.path.join(d, "one.yaml"), "w").write(head + "chain:\n" + e)
        code, out = run(["process", "--map", "sim/map.ply", "--keyframes", "sim/keyframes.txt",
                         "--config", "one.yaml", "--no-octomap", "--no-report", "--plans", "0",
                         "--out", "out", "-q"], cwd=d)
        if code != 0:
            fail("docs/PIPELINE.md", f"the YAML's `{name}` entry does not run (exit {code}): {out.strip()}")


def check_readme_figures():
    if os.environ.get("ASAN_OPTIONS"):
        print("README figures: not checked under the sanitizers (the Release suite checks them)")
        return
    d = os.path.join(work, "demo")
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    code, out = run(["simulate", "--preset", "fr2-desk", "--seed", "1", "--out", "sim", "-q"], cwd=d)
    if code == 0:  # scripts/demo's process
        code, out = run(["process", "--map", "sim/map.ply", "--keyframes", "sim/keyframes.txt", "--gt",
                         "sim/groundtruth_trajectory.txt", "--reference", "sim/reference.ply", "--camera",
                         "sim/scenario.json", "--out", "result", "--tau", "0.02", "--tau", "0.05",
                         "--no-report", "-q"], cwd=d)
    if code != 0:
        fail("README.md", f"the demo did not run (exit {code}): {out.strip()}")
        return
    import json
    s = json.load(open(os.path.join(d, "result", "summary.json")))

    def fig(m):
        f, p = s[m], s[m]["planning"]
        return {
            "points": f"{f['points']:,}",
            "deviation %": f"{f['deviation_pct']:.3f}",
            "F-score @ 0.02 / 0.05": " / ".join(f"{t['fscore']:.3f}" for t in f["per_tau"]),
            "study deviation %": f"{f['study_deviation']['deviation_pct'][3]:.3f}",
            "false obstacles on the path": f"{p['blocked_positions']} / {p['positions']}",
            "occupancy IoU": f"{p['iou']:.3f}",
            "plans found, hitting the truth":
                f"{p['plans']['found']} / {p['plans']['pairs']}, {p['plans']['colliding_with_truth']}",
        }
    want = {"raw map": fig("raw"), "processed": fig("final")}
    text = open(os.path.join(src, "README.md"), encoding="utf-8").read()
    rows = dict((r[0], r[1:]) for r in
                ([c.strip() for c in line.strip().strip("|").split("|")]
                 for line in text.split("\n") if line.startswith("| ")) if len(r) == 3)
    for name in want["raw map"]:
        if name not in rows:
            fail("README.md", f"the demo table has no row '{name}'")
            continue
        for col, got in zip(("raw map", "processed"), rows[name]):
            if got != want[col][name]:
                fail("README.md", f"the demo table's '{name}' ({col}) says {got}, the demo gives {want[col][name]}")


os.makedirs(work, exist_ok=True)
parsed, checked = check_commands()
check_pipeline_md()
check_readme_figures()
print(f"{parsed} complete commands parsed, {checked} synopses and fragments checked")
for f in failures:
    print("FAIL", f)
sys.exit(1 if failures else 0)
