"""The README's commands stay true: every shell command in it is run (at tiny sizes) or
skipped for a stated reason, and its Python examples run.

Commands are taken from the README's fenced blocks; long runs are shortened (``--steps``,
``--robots``, ``--seeds``, ``--trials`` made small), output goes to a temporary folder
and ``runs/phototaxis-...`` stands for a run folder the test makes first. A command the
rules below do not recognise fails the test, so a new README command gets a rule.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
BIN = Path(sys.executable).parent

# commands the test does not run, and why (matched by substring)
NOT_RUN = {
    "python3 -m venv": "the set-up commands: run from a clean clone by hand and by .ci/run",
    "pip install": "installs packages",
    "python -m pytest": "the test suite itself",
    "ruff ": "the linter (CI runs it)",
    "--viewer": "opens a viewer window",
    "--serve": "serves a web viewer until interrupted",
    "embodied view": "the viewer (tests/test_viz.py covers it)",
    "python -m viz": "the viewer (tests/test_viz.py covers it)",
    "--backend ray": "needs a Ray cluster (tests/test_sweep.py covers Ray)",
    "benchmarks/": "a benchmark (minutes; tests/test_benchmarks.py runs them small)",
    "docs/make_": "regenerates docs (tests/test_docs.py runs them small)",
    "--resume": "resume is covered by tests/test_reliability.py",
    "--steps 1000000": "a long run (resume is covered by tests/test_reliability.py)",
}
RUN_PREFIXES = ("python scenarios/", "embodied ")
SMALL = {"--steps": "40", "--robots": "8", "--seeds": "1", "--trials": "1"}


def blocks(lang: str) -> list[str]:
    """Fenced blocks of the README whose opening fence names ``lang`` ('' for none)."""
    return [
        m.group(2)
        for m in re.finditer(r"^```(\w*)\n(.*?)^```", README, re.M | re.S)
        if m.group(1) == lang
    ]


def shell_commands() -> list[str]:
    """Every command of the README's unlabelled blocks (continuations joined, comments
    and ``$`` prompts dropped, output lines skipped)."""
    out = []
    for block in blocks(""):
        text = block.replace("\\\n", " ")
        for line in text.splitlines():
            line = line.strip()
            if line.startswith("$ "):
                line = line[2:]
            elif not line.startswith(("python", "embodied", "ruff", ".", "cd ")):
                continue  # an output line
            line = re.sub(r"\s+#.*$", "", line)
            out.append(" ".join(line.split()))
    return out


def _why_not(cmd: str) -> str | None:
    return next((why for key, why in NOT_RUN.items() if key in cmd), None)


def test_every_readme_command_is_run_or_skipped_for_a_reason():
    cmds = shell_commands()
    assert len(cmds) > 15
    unknown = [c for c in cmds if _why_not(c) is None and not c.startswith(RUN_PREFIXES)]
    unknown = [c for c in unknown if not c.startswith(". .venv")]
    assert not unknown, f"README commands without a rule in tests/test_readme.py: {unknown}"


def test_the_two_setup_commands_use_a_venv_and_ci_runs_the_test_one_exactly():
    setup = [c for c in shell_commands() if c.startswith("python3 -m venv")]
    assert len(setup) >= 2
    quick, tests = setup[0], setup[1]
    assert quick.startswith("python3 -m venv .venv && . .venv/bin/activate && ")
    assert quick.endswith("python scenarios/phototaxis.py")
    assert tests.startswith("python3 -m venv .venv && . .venv/bin/activate && ")
    assert tests.endswith('pip install -e ".[test]" && python -m pytest')
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in ci, ".ci/run must run the README's test command as written"


def _small(cmd: str, work: Path, run_dir: Path) -> list[str]:
    cmd = cmd.replace("runs/phototaxis-.../validation", str(work / "validation"))
    cmd = cmd.replace("runs/phototaxis-...", str(run_dir))
    args = [str(work / a) if a.startswith(("runs/", "sweeps/")) else a for a in shlex.split(cmd)]
    for i, a in enumerate(args[:-1]):
        if a in SMALL:
            args[i + 1] = SMALL[a]
        if a == "--out" and not args[i + 1].startswith(str(work)):
            args[i + 1] = str(work / args[i + 1])
        if a in ("--config", "--file"):
            args[i + 1] = str(work / args[i + 1])
    if args[0] == "python":
        args[0] = sys.executable
    elif args[0] == "embodied":
        args[0] = str(BIN / "embodied")
    runs = args[1].endswith(".py") or args[1:2] == ["run"]
    args = [f"run.steps={SMALL['--steps']}" if a.startswith("run.steps=") else a for a in args]
    if runs and "--list-config" not in args:
        if "--steps" not in args and not any(a.startswith("run.steps=") for a in args):
            args += ["--steps", SMALL["--steps"]]
        if "--robots" not in args and not any(a.startswith("robots.count=") for a in args):
            args += ["--robots", SMALL["--robots"]]
        if "--out" not in args:
            args += ["--out", str(work / f"run-{abs(hash(cmd)) % 10**6}")]
        args += ["--no-rrd", "--force"]
    if args[1:2] == ["sweep"]:
        seeds = ["--seeds", "2", "--batch", "2"] if "--batch" in args else ["--seeds", "1"]
        args += ["--steps", SMALL["--steps"], "--robots", "6", *seeds]
    if args[1:2] == ["validate"]:
        args += ["--steps", "20"]
        args = [a if a != "1,20" else "1,3" for a in args]
    return args


@pytest.mark.slow
def test_readme_commands_run_at_tiny_sizes(tmp_path):
    if shutil.which("embodied", path=str(BIN)) is None:
        pytest.skip(f"the embodied command is not installed beside {sys.executable}")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    run_dir = tmp_path / "phototaxis-run"
    made = subprocess.run(
        [
            sys.executable,
            "scenarios/phototaxis.py",
            "--steps",
            "60",
            "--robots",
            "8",
            "--out",
            str(run_dir),
            "--no-rrd",
            "--quiet",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
        check=False,
    )
    assert made.returncode == 0, made.stderr
    # the files the README's commands name: its own sweep.toml and --config file
    toml = next(b for b in blocks("toml") if "[grid]" in b)
    (tmp_path / "sweep.toml").write_text(toml)
    tomllib.loads(toml)
    config = next(b for b in blocks("toml") if "[run]" in b and "[grid]" not in b)
    tomllib.loads(config)
    (tmp_path / "my.toml").write_text(config)  # its run.steps: the command's --steps wins
    ran = 0
    for cmd in shell_commands():
        if _why_not(cmd) is not None or not cmd.startswith(RUN_PREFIXES):
            continue
        args = _small(cmd, tmp_path, run_dir)
        r = subprocess.run(
            args, cwd=ROOT, capture_output=True, text=True, timeout=600, env=env, check=False
        )
        expect = 2 if "exchange.rate=2" in cmd else 0  # the README's bad-input example
        assert r.returncode == expect, f"{cmd}\n-> {args}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
        if expect == 2:
            assert "error: exchange.rate = 2.0: a number in [0, 1] 1/step" in r.stderr
        assert "Traceback" not in r.stderr, cmd
        ran += 1
    assert ran >= 10
    assert (tmp_path / "khepera7" / "controller.py").exists()
    assert (tmp_path / "validation" / "summary.csv").exists()


def test_readme_python_examples_run(tmp_path):
    code = "\n".join(blocks("python"))
    code = code.replace('"robots.count": 50', '"robots.count": 8').replace("run(1000)", "run(50)")
    code = code.replace("steps=100", "steps=20")
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert namespace["world"].step_index == 50


@pytest.mark.parametrize(
    ("marker", "preset"), [("task.source=food", "FOOD"), ("task.station_reserve", "RESERVE")]
)
def test_the_survival_condition_commands_are_the_judged_conditions(marker, preset):
    """The README's food and stations-that-run-empty commands set exactly
    scenarios.survival.FOOD and RESERVE (what results.md judges), so they cannot drift
    apart."""
    import shlex

    import scenarios.survival
    from embodied.config import parse_set

    line = next(c for c in shell_commands() if marker in c)
    words = shlex.split(line)
    sets = [words[i + 1] for i, w in enumerate(words) if w == "--set"]
    got = parse_set(sets)
    want = getattr(scenarios.survival, preset)
    assert {k: list(v) if isinstance(v, tuple) else v for k, v in got.items()} == want


def test_the_box_trial_command_is_the_judged_condition():
    """The README's box-pushing trial command is results.md's push-ahead condition of the
    papers' own trial (but for task.switch, which one lamp never uses), and the same
    configuration once resolved."""
    import shlex

    from embodied.config import parse_set
    from embodied.scenario import get_scenario

    sys.path.insert(0, str(ROOT / "docs"))
    import make_results

    line = next(c for c in shell_commands() if "task.lanes=24" in c and "episode" in c)
    words = shlex.split(line)
    got = parse_set([words[i + 1] for i, w in enumerate(words) if w == "--set"])
    want = {k: v for k, v in make_results.BOX_TRIALS_AHEAD.items() if k != "task.switch"}
    sc = get_scenario("box_pushing")
    assert sc.config(got).to_dict()["task"] == {
        **sc.config(want).to_dict()["task"],
        "switch": sc.config({}).task.switch,
    }
    drop = ("task",)
    a = {k: v for k, v in sc.config(got).to_dict().items() if k not in drop}
    b = {k: v for k, v in sc.config(want).to_dict().items() if k not in drop}
    assert a == b
