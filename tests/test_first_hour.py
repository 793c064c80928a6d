"""A new user's first hour (issue 19): each test would have caught one of the problems."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
import socket
import subprocess
import sys
import tarfile
import threading
from pathlib import Path

import numba as nb
import numpy as np
import pytest

from embodied.compilenotice import HEADER, CompileNotice
from embodied.progress import Progress
from embodied.scenario import get_scenario
from embodied.snapshots import load_genomes
from embodied.sweep import _extract, read_sweep_file, sweep_main
from tests.conftest import make_world

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _py(code: str, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


# a module missing: the import system refuses it, as on a machine without it
WITHOUT = "import sys; sys.modules[{name!r}] = None; sys.argv[0] = 'embodied'; "


def _cli_without(module: str, *args: str) -> subprocess.CompletedProcess:
    code = WITHOUT.format(name=module) + "from embodied.cli import main; sys.exit(main())"
    return _py(code, *args)


# ------------------------------------------------------------------ sweep (items 3, 6, 9)


def test_ray_backend_without_ray_says_how_to_install_and_writes_nothing(tmp_path):
    out = tmp_path / "s"
    r = _cli_without("ray", "sweep", "phototaxis", "--backend", "ray", "--out", str(out))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert "needs Ray, which is not installed" in r.stderr and "[ray]" in r.stderr
    assert not out.exists()  # no sweep.json left behind


def test_run_archives_unpack_on_every_python_and_refuse_escapes(tmp_path):
    # Python 3.11.0 to 3.11.3 have no extractall(filter=...): the Ray backend used it
    src = tmp_path / "src"
    (src / "sub").mkdir(parents=True)
    (src / "sub" / "a.txt").write_text("x")
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        tar.add(src, arcname=".")
    _extract(buf.getvalue(), tmp_path / "dst")
    assert (tmp_path / "dst" / "sub" / "a.txt").read_text() == "x"
    for name, kind in (("../evil.txt", tarfile.REGTYPE), ("link", tarfile.SYMTYPE)):
        bad = io.BytesIO()
        with tarfile.open(fileobj=bad, mode="w") as tar:
            info = tarfile.TarInfo(name)
            info.type = kind
            info.linkname = "/etc/passwd"
            tar.addfile(info, io.BytesIO(b""))
        with pytest.raises(ValueError, match="unsafe member"):
            _extract(bad.getvalue(), tmp_path / "dst2")
    assert not (tmp_path / "evil.txt").exists()
    # the route of a Python without extraction filters (3.11.0 to 3.11.3)
    with pytest.MonkeyPatch.context() as mp:
        mp.delattr(tarfile, "data_filter", raising=False)  # absent already before 3.11.4
        _extract(buf.getvalue(), tmp_path / "dst3")
    assert (tmp_path / "dst3" / "sub" / "a.txt").read_text() == "x"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_sweep_on_a_ray_cluster_through_a_ray_client_address(tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install -e '.[ray]')")
    pytest.importorskip("grpc", reason="Ray's client is not installed (pip install 'ray[client]')")
    ray_cli = shutil.which("ray", path=str(BIN))
    if ray_cli is None:
        pytest.skip(f"the ray command is not installed beside {sys.executable}")
    gcs, client = _free_port(), _free_port()
    tmp = Path("/tmp") / f"ray-i19-{gcs}"  # Ray's socket paths must stay short
    # Ray 2.61 starts clusters with token authentication: a token of this test's own
    # (generated under a home of its own, not the user's ~/.ray), shared by every call
    home = tmp_path / "home"
    home.mkdir()
    gen = [ray_cli, "get-auth-token", "--generate"]
    g = subprocess.run(gen, capture_output=True, text=True, env={**os.environ, "HOME": str(home)})
    token = home / ".ray" / "auth_token"
    env = {**os.environ, "RAY_AUTH_TOKEN_PATH": str(token)} if g.returncode == 0 else None
    # the head in the foreground (--block), in a session of its own: stopping it stops
    # this test's cluster only (`ray stop` would stop every Ray on the machine)
    start = [
        ray_cli, "start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={gcs}",
        f"--ray-client-server-port={client}", "--num-cpus=2", "--include-dashboard=false",
        f"--temp-dir={tmp}", "--disable-usage-stats",
    ]  # fmt: skip
    log = open(tmp_path / "head.log", "w")
    head = subprocess.Popen(start, stdout=log, stderr=log, env=env, start_new_session=True)
    try:
        up = _wait_for_port(client, head, 300)
        assert up, (tmp_path / "head.log").read_text()[-2000:]
        out = tmp_path / "s"
        cmd = [
            str(BIN / "embodied"), "sweep", "phototaxis", "--seeds", "2",
            "--grid", "exchange.protocol=pgta,none", "--steps", "200", "--robots", "6",
            "--backend", "ray", "--address", f"ray://127.0.0.1:{client}", "--out", str(out),
        ]  # fmt: skip
        s = subprocess.run(cmd, capture_output=True, text=True, timeout=900, check=False, env=env)
        assert s.returncode == 0, s.stderr[-3000:]
        rows = list(csv.DictReader(open(out / "results.csv")))
        assert len(rows) == 4 and all(x["status"] == "completed" for x in rows)
        local = tmp_path / "local"
        cmd_local = [c for c in cmd if not c.startswith(("ray", "--backend", "--address"))]
        cmd_local[cmd_local.index(str(out))] = str(local)
        subprocess.run(cmd_local, capture_output=True, timeout=900, check=True)
        a = list(csv.DictReader(open(local / "results.csv")))
        for x, y in zip(rows, a, strict=True):
            x.pop("wall_time_s"), y.pop("wall_time_s")
            assert x == y  # the same numbers as local workers
    finally:
        _stop_group(head)
        log.close()
        shutil.rmtree(tmp, ignore_errors=True)


def _wait_for_port(port: int, proc: subprocess.Popen, timeout: float) -> bool:
    """Whether 127.0.0.1:port accepts a connection before ``proc`` ends or the timeout."""
    import time

    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return True
        except OSError:
            time.sleep(0.5)
    return False


def _stop_group(proc: subprocess.Popen) -> None:
    """SIGTERM the process group ``proc`` leads, then SIGKILL what is left after 60 s."""
    import signal

    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(60)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def test_ray_address_that_nobody_answers_is_one_line(tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install -e '.[ray]')")
    pytest.importorskip("grpc", reason="Ray's client is not installed (pip install 'ray[client]')")
    out = tmp_path / "s"
    r = subprocess.run(
        [str(BIN / "embodied"), "sweep", "phototaxis", "--backend", "ray", "--address",
         f"ray://127.0.0.1:{_free_port()}", "--out", str(out)],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr[-2000:]
    assert "error: --address = 'ray://127.0.0.1:" in r.stderr and "Traceback" not in r.stderr
    assert r.stderr.startswith("connecting to ray://127.0.0.1:")  # said before the wait
    assert not out.exists()


def test_ray_connection_says_it_retries(monkeypatch, capsys):
    """Ray's client server can take 40 s to report a failed start; the sweep says it is
    connecting and that it tries again, instead of waiting in silence (a fake Ray whose
    first two connections fail as a slow client server's do)."""
    import types

    from embodied import sweep

    calls = []

    def init(address=None, **kwargs):
        calls.append(address)
        if len(calls) < 3:
            raise ConnectionError("Initialization failure from server: SpecificServer")

    fake = types.SimpleNamespace(is_initialized=lambda: False, init=init)
    monkeypatch.setitem(sys.modules, "ray", fake)
    monkeypatch.setitem(sys.modules, "grpc", types.SimpleNamespace())
    monkeypatch.setattr(sweep.time, "sleep", lambda s: None)
    assert sweep._connect_ray("ray://h:10001") is fake and len(calls) == 3
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "connecting to ray://h:10001 ..."
    assert err[1:] == [
        "Ray's client server did not start in time; trying again (2 of 3)",
        "Ray's client server did not start in time; trying again (3 of 3)",
    ]
    calls.clear()
    assert sweep._connect_ray("ray://h:10001", quiet=True) is fake
    assert capsys.readouterr().err == ""


def test_sweep_file_takes_dotted_keys_and_nested_tables(tmp_path):
    f = tmp_path / "sweep.toml"
    f.write_text(
        "seeds = 2\nsweep_seed = 4\n[grid]\nexchange.rate = [0.1, 0.5]\n"
        '"exchange.protocol" = ["pgta", "none"]\n'
        '[grid.controller]\ninputs = [["ir"], ["ir", "light"]]\n'
        "[set.run]\nsteps = 30\n[set]\nrobots.count = 6\n"
    )
    grid, fixed, seeds, seed = read_sweep_file(f)
    assert grid == {
        "exchange.rate": [0.1, 0.5],
        "exchange.protocol": ["pgta", "none"],
        "controller.inputs": [["ir"], ["ir", "light"]],
    }
    assert fixed == {"run.steps": 30, "robots.count": 6} and (seeds, seed) == (2, 4)
    f.write_text("[grid]\nexchange.rate = 0.1\n")
    with pytest.raises(Exception, match="grid.exchange.rate = 0.1: a non-empty list"):
        read_sweep_file(f)
    f.write_text("seed = 3\n")
    with pytest.raises(Exception, match="not a sweep file key"):
        read_sweep_file(f)
    # end to end, the command line winning over the file
    f.write_text(
        "seeds = 3\n[grid]\nexchange.protocol = ['pgta', 'none']\n[set]\nrun.steps = 5000\n"
    )
    out = tmp_path / "s"
    args = ["phototaxis", "--file", str(f), "--seeds", "1", "--steps", "30", "--robots", "6"]
    assert sweep_main([*args, "--out", str(out), "--quiet", "--workers", "1"]) == 0
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [r["param:exchange.protocol"] for r in rows] == ["pgta", "none"]
    assert {r["steps"] for r in rows} == {"30"}


def test_without_matplotlib_sweeps_and_validate_say_so_and_write_no_png(tmp_path):
    out = tmp_path / "s"
    r = _cli_without(
        "matplotlib", "sweep", "phototaxis", "--seeds", "1", "--steps", "40", "--robots", "8",
        "--workers", "1", "--out", str(out),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "plots: none written: matplotlib is not installed" in r.stdout
    assert not list(out.glob("*.png"))
    quiet = _cli_without(
        "matplotlib", "sweep", "phototaxis", "--seeds", "1", "--steps", "40", "--robots", "8",
        "--workers", "1", "--out", str(tmp_path / "q"), "--quiet",
    )  # fmt: skip
    assert quiet.returncode == 0 and quiet.stdout == "", quiet.stderr
    assert quiet.stderr.strip() == "plots: none written: matplotlib is not installed " + (
        "(pip install matplotlib, or the [plots] extra: pip install -e '.[plots]')"
    )
    run = out / "runs" / "c000-r000"
    r = _cli_without(
        "matplotlib", "validate", str(run), "--trials", "1", "--steps", "10", "--no-baseline",
        "--out", str(tmp_path / "v"),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "validation.png: none written: matplotlib is not installed" in r.stdout
    assert "validation.png" not in r.stdout.split("written: ")[1].splitlines()[0]
    assert not (tmp_path / "v" / "validation.png").exists()


@pytest.mark.parametrize(
    "script",
    [
        "make_selection.py",
        "make_odneat.py",
        "make_monee.py",
        "make_box_central.py",
        "make_results.py",
        "make_reality_gap.py",
    ],
)
def test_page_scripts_without_matplotlib_stop_in_one_line_before_any_run(tmp_path, script):
    work, out = tmp_path / "work", tmp_path / "page" / "page.md"
    args = ["--work", str(work)]
    if script != "make_reality_gap.py":
        args += ["--out", str(out)] if script != "make_results.py" else ["--docs", str(out.parent)]
    code = WITHOUT.format(name="matplotlib") + (
        f"import runpy; runpy.run_path('docs/{script}', run_name='__main__')"
    )
    r = _py(code, *(["--quick"] if script.startswith(("make_sel", "make_od", "make_mo")) else []),
            *args)  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert r.stderr == (
        "error: this page's figures need matplotlib, which is not installed: "
        "python -m pip install -e '.[plots]'\n"
    )
    assert not work.exists() and not out.exists()


# ------------------------------------------------------------------ validate (items 4, 10)


def test_validate_table_model_from_a_clone_without_table_and_bad_noise(tmp_path):
    sc = get_scenario("phototaxis")
    from embodied.runner import RunOptions, run_scenario

    run = tmp_path / "run"
    cfg = sc.config({"robots.count": 6, "run.steps": 40})
    run_scenario(sc, cfg, RunOptions(out=run, no_rrd=True, quiet=True))
    emb = str(BIN / "embodied")
    r = subprocess.run(
        [emb, "validate", str(run), "--ir-model", "table", "--trials", "1", "--steps", "10",
         "--no-baseline", "--out", str(tmp_path / "v")],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    conds = {row["condition"] for row in csv.DictReader(open(tmp_path / "v" / "summary.csv"))}
    assert conds == {"noise x1", "IR table"}
    for opt, bad in (("--noise", "abc"), ("--noise", "-1"), ("--robots", "x"), ("--robots", "0")):
        r = subprocess.run(
            [emb, "validate", str(run), opt, bad], capture_output=True, text=True, timeout=300,
            check=False,
        )  # fmt: skip
        assert r.returncode == 2
        assert r.stderr.startswith(f"error: {opt} = '{bad}': "), r.stderr


# ------------------------------------------------------------------ small things (item 10)


def test_list_config_into_a_closed_pipe_ends_quietly():
    emb = str(BIN / "embodied")
    for cmd in (f"{emb} run wandering --list-config | head -1",
                f"{sys.executable} scenarios/phototaxis.py --list-config | head -1"):  # fmt: skip
        r = subprocess.run(
            ["bash", "-o", "pipefail", "-c", cmd], cwd=ROOT, capture_output=True, text=True,
            timeout=300, check=False,
        )  # fmt: skip
        assert r.stdout.startswith("key"), r.stdout
        assert "Traceback" not in r.stderr and "BrokenPipe" not in r.stderr, r.stderr
        assert r.returncode == 0


def test_no_eta_until_a_rate_is_known():
    stream = io.StringIO()
    sc = get_scenario("straight_line")
    world = sc.world(sc.config({"robots.count": 2}))
    prog = Progress(30_000, "x", stream=stream)
    prog.on_start(world)
    world.step()
    prog.on_step(world)  # the first step (start-up and compiling) is not timed
    assert stream.getvalue() == ""
    world.step()
    first = prog._line(world, prog._rate_t0 + 0.1)  # too soon for a rate
    assert "ETA     ?" in first and "? steps/s" in first, first
    prog._rate_t0 -= 1.0  # a second after the first step, 100 steps later
    for _ in range(99):
        world.step()
    line = prog._line(world, prog._rate_t0 + 1.0)
    assert "100 steps/s" in line and "ETA   299s" in line, line
    prog._rate_s0 = world.step_index  # no step timed yet, however long ago: no rate
    assert "? steps/s" in prog._line(world, prog._rate_t0 + 5.0)
    prog._rate_s0 -= 100
    prog._rate_t0 += 0.95  # the same 100 steps in 0.05 s (a small, fast run): a rate
    line = prog._line(world, prog._rate_t0 + 0.05)
    assert "2,000 steps/s" in line and "ETA    15s" in line, line


def test_user_facing_text_says_textbook_chapter_not_the_seed():
    r = subprocess.run([str(BIN / "embodied"), "list"], capture_output=True, text=True, check=True)
    assert "the seed" not in r.stdout and "textbook" in r.stdout
    text = (ROOT / "embodied" / "standalone.py").read_text()  # copied as controller.py
    assert "the seed" not in text and "textbook chapter" in text
    for path in ("embodied/validate.py", "scenarios/cleaning.py", "docs/scenarios.md"):
        assert "the seed'" not in (ROOT / path).read_text(), path


def test_compile_notice_reports_a_compilation_and_nothing_when_cached():
    @nb.njit(cache=False)
    def fresh(x):  # a kernel nobody compiled before
        return x * 2.0 + 1.0

    stream = io.StringIO()
    with CompileNotice(stream=stream) as notice:
        fresh(np.ones(3))
        notice.finish()
        fresh(np.ones(4))  # compiled already: silent
    text = stream.getvalue()
    assert text.startswith(HEADER) and "once per machine" in HEADER
    assert text.count("compiled 1 kernel in") == 1 and text.count(HEADER) == 1, text
    stream = io.StringIO()
    with CompileNotice(stream=stream) as notice:
        fresh(np.ones((2, 2)))  # a new signature: a compilation
        notice.finish()
        fresh(np.ones((2, 2, 2)))  # after the report: a line of its own
    lines = stream.getvalue().splitlines()
    assert lines[-1].startswith(f"{HEADER}: test_first_hour.fresh in "), lines
    assert notice.total > 0  # the late kernel counts in the run's compile time too
    stream = io.StringIO()
    with CompileNotice(stream=stream, quiet=True):
        nb.njit(lambda x: x + 3)(1.0)
    assert stream.getvalue() == ""


# ------------------------------------------------------------------ README example (item 8)


def test_readme_survival_key_changes_the_run(tmp_path):
    # mutation.sigma is PGTA's; mEDEA mutates with exchange.medea.sigma_init (the README)
    from embodied.runner import RunOptions, run_scenario

    sc = get_scenario("survival")
    finals = {}
    for key, value in (("exchange.medea.sigma_init", 0.05), ("exchange.medea.sigma_init", 0.1)):
        over = {"robots.count": 8, "run.steps": 120, "exchange.medea.lifetime": 40, key: value}
        out = tmp_path / f"{key}-{value}"
        run_scenario(sc, sc.config(over), RunOptions(out=out, no_rrd=True, quiet=True))
        finals[(key, value)] = load_genomes(out)["genomes"][-1]
        assert json.loads((out / "summary.json").read_text())["status"] == "completed"
    a = finals[("exchange.medea.sigma_init", 0.05)]
    b = finals[("exchange.medea.sigma_init", 0.1)]
    assert not np.array_equal(a, b)  # the README's key has an effect


def test_steps_per_second_leaves_out_the_compile_time(tmp_path):
    # a first run's rate counted numba's compile in (issue 19's newcomer saw 160 steps/s)
    from embodied.record import Recorder, RunFolder

    w = make_world(4)
    w.run(10)
    rec = Recorder(RunFolder(tmp_path / "run"), w.cfg, meta={})
    s = rec.summary(w, "completed", 2.0, extra={"compile_time_s": 1.5})
    assert s["steps_per_second"] == 20.0 and s["wall_time_s"] == 2.0
    assert rec.summary(w, "completed", 2.0)["steps_per_second"] == 5.0


def test_compile_notice_keeps_talking_while_one_kernel_compiles():
    """A log gets a 'still compiling' line every 5 s of one long compilation (a newcomer
    saw 27 s of silence while sense_kernel compiled); a terminal line shows the seconds.
    Driven with made-up times through ``tick``, the heartbeat thread's body."""
    from types import SimpleNamespace

    from embodied import compilenotice

    def kernel():
        pass

    ev = SimpleNamespace(data={"dispatcher": SimpleNamespace(py_func=kernel)})
    stream = io.StringIO()
    notice = CompileNotice(stream=stream)
    notice._beat = threading.Thread()  # no real heartbeat: the test calls tick itself
    notice.on_start(ev)
    t0 = notice._t_start
    for dt in (1.0, 4.0, 6.0, 8.0, 11.0, 12.0):
        notice.tick(t0 + dt)
    lines = [x for x in stream.getvalue().splitlines() if "still compiling" in x]
    assert len(lines) == 2 and compilenotice.EVERY == 5.0, lines
    assert lines[0] == (
        "  still compiling test_first_hour.kernel (6 s on it; 0 kernels done before it, in 0 s)"
    )
    assert lines[1].startswith("  still compiling test_first_hour.kernel (11 s on it")
    notice.on_end(ev)
    notice.tick(t0 + 30.0)  # nothing compiling: nothing to say
    assert stream.getvalue().count("still compiling") == 2
    notice.on_start(ev)  # a line falls due just as the next kernel starts: no "0 s on it"
    notice._last_line = notice._t_start - 6.0
    notice.tick(notice._t_start + 0.2)
    assert stream.getvalue().splitlines()[-1] == (
        "  still compiling test_first_hour.kernel (just started; 1 kernel done before it, in "
        f"{notice.seconds:.0f} s)"
    )
    notice.on_end(ev)
    tty = io.StringIO()
    tty.isatty = lambda: True  # type: ignore[method-assign]
    notice = CompileNotice(stream=tty)
    notice._beat = threading.Thread()
    notice.on_start(ev)
    notice.tick(notice._t_start + 3.0)
    assert tty.getvalue().endswith("now test_first_hour.kernel (3 s)\033[K")
    quiet = CompileNotice(stream=io.StringIO(), quiet=True)
    quiet.on_start(ev)
    quiet.tick(quiet._t_start + 60.0)
    assert quiet.stream.getvalue() == "" and quiet._beat is None


def test_the_summary_line_counts_the_compiling_before_the_first_step(tmp_path, capsys):
    """The compile notice counts the kernels compiled while the world is built; the
    summary line's time and its compiling count them too (a newcomer read 88 s in the
    notice, 62 s in the line; another read a run time of 27 s for a 40-s run)."""
    from embodied.record import RunFolder
    from embodied.runner import RunOptions, _report

    w = make_world(4)
    w.run(10)
    summary = {
        "wall_time_s": 81.2,
        "steps_per_second": 1590.0,
        "compile_time_s": 62.4,
        "compile_before_run_s": 26.0,
        "setup_s": 27.5,
        "first_interval": None,
        "last_interval": None,
    }
    folder = RunFolder(tmp_path / "run")
    opts, sc = RunOptions(out=tmp_path / "run"), get_scenario("phototaxis")

    def printed() -> str:
        _report(opts, sc, w, folder, summary, None, "completed")
        return capsys.readouterr().out

    line = printed().splitlines()[0]
    assert "4 robots, 108.7 s in all (1,590 steps/s once compiled)" in line  # not 30,000 / 81.2
    assert line.endswith(", 88.4 s of it compiling kernels (once per machine)")
    summary["compile_time_s"], summary["compile_before_run_s"] = 0.0, 0.1  # a warm cache
    assert "compiling" not in printed()
    summary["steps_this_session"] = 4  # a resumed run: 10 steps in all, 4 of them now
    line = printed().splitlines()[0]
    assert "10 steps (4 of them in this session)" in line and "(1,590 steps/s)" in line
    last = {"mean_performance": 0.5, **{f"external_m{i}": float(i) for i in range(5)}}
    summary["first_interval"], summary["last_interval"] = {"mean_performance": 0.1}, last
    text = printed()
    assert "external_m3: 3" in text and "external_m4" not in text
    assert "(1 more external_* column in metrics.csv)" in text  # not silently dropped


def test_warm_up_starts_only_where_it_helps(monkeypatch):
    from embodied import warmup
    from embodied.scenario import Scenario

    sc = get_scenario("phototaxis")
    cfg = sc.config({"robots.count": 4})
    monkeypatch.setattr(warmup, "cache_is_cold", lambda: True)
    monkeypatch.setenv("EMBODIED_WARMUP", "0")
    assert warmup.start(sc, cfg) is None  # switched off
    monkeypatch.delenv("EMBODIED_WARMUP")
    monkeypatch.setattr(warmup.os, "cpu_count", lambda: 1)
    assert warmup.start(sc, cfg) is None  # one CPU: nothing to gain
    monkeypatch.setattr(warmup.os, "cpu_count", lambda: 2)
    unknown = Scenario(**{**sc.__dict__, "name": "not-registered"})
    assert warmup.start(unknown, cfg) is None  # the child could not build it
    monkeypatch.setattr(warmup, "cache_is_cold", lambda: False)
    assert warmup.start(sc, cfg) is None  # everything cached already


def test_warm_up_process_never_outlives_its_run():
    from embodied.warmup import WarmUp

    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    assert WarmUp(proc).close() != 0 and proc.poll() is not None  # killed, not awaited
    done = subprocess.Popen([sys.executable, "-c", "pass"])
    done.wait()
    assert WarmUp(done).close() == 0


@pytest.mark.slow
def test_warm_up_compiles_the_exchange_kernels_into_an_empty_cache(tmp_path):
    # the real second process, on a cold cache: it must leave pgta_step, the CSV
    # formatter and the small kernels between sensing and physics in the cache, for the
    # run to load instead of compiling them, and leave sensing and settling to the run
    doc = get_scenario("phototaxis").config({"robots.count": 4}).to_dict()
    env = {**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    proc = subprocess.run(
        [sys.executable, "-m", "embodied.warmup", "phototaxis"],
        input=json.dumps(doc, default=str),
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    names = {p.name.split("-")[0] for p in tmp_path.rglob("*.nbi")}
    after_sensing = {
        "kernels.percepts_to_inputs",
        "controllers._perceptron",
        "kernels.drive",
        "kernels.first_nonfinite",
    }
    assert {"pgta.pgta_step", "textrows._format_rows", *after_sensing} <= names, sorted(names)
    assert not {"sensors.sense_kernel", "kernels.settle"} & names  # the run's own part


def test_viewer_without_a_display_is_refused_before_anything_compiles(tmp_path):
    # a headless server with an empty numba cache: the refusal must come first, alone
    env = {
        k: v for k, v in __import__("os").environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")
    }
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    out = tmp_path / "run"
    r = subprocess.run(
        [sys.executable, "scenarios/phototaxis.py", "--steps", "5", "--out", str(out), "--viewer"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is Linux's (DISPLAY / WAYLAND_DISPLAY)")
    assert r.returncode == 2, r.stderr
    assert r.stderr.splitlines() == [
        "error: --viewer: the viewer needs a display (DISPLAY or WAYLAND_DISPLAY is not set "
        "or unusable): use --serve for the web viewer instead"
    ], r.stderr
    assert not out.exists() and not any((tmp_path / "cache").rglob("*.nbi"))


def test_a_folder_named_embodied_where_python_starts_is_named_not_obscure(tmp_path):
    """From the folder that holds a clone (itself named embodied, without __init__.py),
    Python takes the clone for the package ahead of an editable install; the README's
    library snippet then failed with "cannot import name 'Arena' from 'embodied'
    (unknown location)". A regular install is found past it and works."""
    (tmp_path / "embodied").mkdir()
    code = "from embodied.scenario import get_scenario; print(get_scenario('phototaxis').name)"
    r = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    import site

    dirs = [Path(d) for d in site.getsitepackages()]
    editable = any(list(d.glob("__editable__*embodied*")) for d in dirs)
    if not editable:  # a regular install is found past the folder
        assert r.returncode == 0 and r.stdout == "phototaxis\n", r.stderr
        return
    assert r.returncode == 1
    assert r.stderr.strip().splitlines()[-1] == (
        f"ImportError: Python took {tmp_path / 'embodied'} for the embodied package: a "
        "folder named embodied without __init__.py (a clone of the repository?) in the "
        "folder Python started in hides the installed package there; start Python in "
        "another folder (the clone itself works)"
    ), r.stderr
