"""Crossing the reality gap: validate evolved controllers, export them for real robots.

``embodied validate RUN_DIR`` takes genomes from a finished or checkpointed run (the final
population, one robot's genome given to every robot, or the most common lineage's) and
evaluates them frozen (no exchange, no mutation) in fresh worlds, under conditions:
noise scaled (``--noise 0,1,2`` multiplies every sensor and motor noise and the per-robot
sensor variation), another IR model (``--ir-model table``: the real Khepera tables shipped in
``embodied/data/khepera-ir``, or ``--table FILE``), another robot
count (``--robots 1,20``; 1 is the lone robot), arena variants (``--variant KEY=VALUE``),
each over ``--trials`` seeds (fresh start poses and sensor variation), next to the
scenario's hand-designed baseline under the same conditions. Scores are the scenario's
external measures (the true task outcome) beside the internal performance the robots
evolved on; per condition both the mean ``f_avg`` and the worst case ``f_min`` over trials
(eqs. 4.1 and 4.2 of the evolutionary-robotics textbook chapter this project
follows) and the spread are reported.

Output in ``RUN_DIR/validation/`` (or ``--out``): ``validation.csv`` (one row per genome
set x condition x trial), ``summary.csv`` (printed too) and ``validation.png``.

``embodied export RUN_DIR --robot K --out DIR`` writes ``controller.json`` (architecture,
genes, sensor order, input and output scaling, robot model) and ``controller.py``
(:mod:`embodied.standalone`, standard library only).
"""

from __future__ import annotations

import contextlib
import json
import math
import shutil
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from embodied.args import Parser, path_arg
from embodied.config import Config, ConfigError, build_config, parse_set
from embodied.record import make_folder, write_table
from embodied.snapshots import load_genomes
from embodied.sweep import NO_MATPLOTLIB

__all__ = ["export", "export_main", "load_run", "validate", "validate_main"]

# raw units a real robot reports, per input group: IR and light as 10-bit counts
RAW_SCALE = {"ir": 1023.0, "light": 1023.0, "ground": 1.0, "battery": 1.0, "contact": 1.0}


@dataclass
class Run:
    folder: Path
    scenario: Any
    cfg: Config
    genomes: np.ndarray
    founders: np.ndarray | None
    step: int


def load_run(folder: Path) -> Run:
    """A run folder's scenario, configuration and latest genomes.

    Raises:
        ConfigError: not a run folder, no genomes, or an unknown scenario.
    """
    from embodied.scenario import get_scenario

    cfg_path = folder / "config.json"
    try:
        doc = json.loads(cfg_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise ConfigError(
            "RUN_DIR", str(folder), "a run folder with a readable config.json"
        ) from None
    sc = get_scenario(doc.get("scenario", "?"))
    try:
        cfg = build_config(data=doc["config"], task_type=sc.task)
    except ConfigError as exc:
        raise ConfigError(
            "RUN_DIR", str(folder), f"a run of this version of {sc.name} ({exc})"
        ) from None
    genomes = founders = None
    step = -1
    try:
        g = load_genomes(folder, mmap=True)
    except ConfigError:
        g = None  # missing or unreadable: the checkpoint below may still have genomes
    if g is not None and len(g["steps"]):
        genomes, founders = np.array(g["genomes"][-1]), np.array(g["founders"][-1])
        step = int(g["steps"][-1])
    try:
        from embodied.checkpoint import load_checkpoint

        header, payload = load_checkpoint(folder)
        if header["step"] > step:
            # format 5 keeps the genomes of its own step; older ones the whole state
            arrays = payload if "genome" in payload else payload["world"]["arrays"]
            genomes, founders, step = arrays["genome"], arrays["gene_founder"], header["step"]
    except ConfigError:
        pass
    if genomes is None:
        raise ConfigError("RUN_DIR", str(folder), "a run folder with genomes.npy or a checkpoint")
    return Run(folder, sc, cfg, np.asarray(genomes, dtype=float), founders, step)


def genome_set(run: Run, which: str, robot: int | None) -> tuple[str, np.ndarray]:
    """(label, genomes to cycle over robots) for population / robot K / lineage."""
    g = run.genomes
    if robot is not None:
        if not 0 <= robot < len(g):
            raise ConfigError("--robot", robot, f"a robot id in [0, {len(g) - 1}]")
        return f"robot {robot}", g[robot : robot + 1]
    if which == "lineage":
        if run.founders is None or run.founders.shape[1] == 0:
            raise ConfigError("--lineage", str(run.folder), "a run with lineage records")
        counts = np.bincount(run.founders.ravel())
        top = int(counts.argmax())
        share = (run.founders == top).mean(axis=1)
        k = int(share.argmax())
        return f"lineage {top} (robot {k})", g[k : k + 1]
    return "population", g


def _condition_cfg(base: Config, cond: dict[str, Any]) -> Config:
    c = base
    over: dict[str, Any] = {"exchange.protocol": "none", "exchange.mutation_rate": 0.0}
    s = cond.get("noise", 1.0)
    for key in (
        "sensors.ir.noise_sd",
        "sensors.ir.gain_sd",
        "sensors.ir.offset_sd",
        "sensors.light.noise_sd",
        "sensors.light.gain_sd",
        "sensors.ground.noise_sd",
        "motors.noise_sd",
    ):
        sec, _, leaf = key.rpartition(".")
        obj = c
        for part in sec.split("."):
            obj = getattr(obj, part)
        over[key] = min(1.0, getattr(obj, leaf) * s)
    over.update(cond.get("set", {}))
    return c.replace(**over)


def _trial_world(run: Run, cfg: Config, genomes: np.ndarray, baseline: bool) -> Any:
    """The world of one trial, with the genomes given to its robots.

    Raises:
        ConfigError: the condition's configuration is refused, or the genomes do not fit.
    """
    sc = run.scenario
    if baseline:
        cfg = cfg.replace(**sc.baseline)
    world = sc.world(cfg)
    if not baseline and world.genome.shape[1] != genomes.shape[1]:
        raise ConfigError(
            "RUN_DIR",
            str(run.folder),
            f"genomes of length {world.genome.shape[1]} (the run has "
            f"{genomes.shape[1]}: incompatible scenario or configuration)",
        )
    if not baseline:
        world.set_genomes(genomes[np.arange(world.n) % len(genomes)])
    return world


def _trial(run: Run, cfg: Config, genomes: np.ndarray, steps: int, baseline: bool) -> dict:
    sc = run.scenario
    world = _trial_world(run, cfg, genomes, baseline)
    if baseline:
        cfg = cfg.replace(**sc.baseline)
    ev = sc.evaluator(cfg) if sc.evaluator is not None else None
    rows = []
    perf = []
    for t in range(steps):
        world.step()
        if ev is not None:
            ev.step(world)
        if (t + 1) % cfg.record.every == 0 or t + 1 == steps:
            rows.append(ev.row(world) if ev is not None else {})
            perf.append(float(world.performance.mean()))
    out = {"internal_performance": float(np.mean(perf)) if perf else math.nan}
    keys = rows[0].keys() if rows else []
    for k in keys:
        vals = [r[k] for r in rows if r[k] == r[k]]
        out[k] = float(np.mean(vals)) if vals else math.nan
    return out


def validate(
    folder: Path,
    *,
    which: str = "population",
    robot: int | None = None,
    trials: int = 5,
    noise: Sequence[float] = (1.0,),
    ir_models: Sequence[str] = (),
    table: str | None = None,
    robots: Sequence[int] = (),
    variants: Sequence[str] = (),
    steps: int | None = None,
    seed: int = 1000,
    baseline: bool = True,
    out: Path | None = None,
    quiet: bool = False,
    force: bool = True,
) -> list[dict[str, Any]]:
    """Evaluate genomes of a run under conditions; see the module docstring.

    Raises:
        ConfigError: a value is refused, or (``force`` false) ``out`` holds a validation;
            every check is made before the first trial.
    """
    run = load_run(folder)
    label, genomes = genome_set(run, which, robot)
    base = run.cfg
    steps = min(base.run.steps, 3000) if steps is None else steps
    if steps < 1:
        raise ConfigError("--steps", steps, "an integer >= 1 (steps per trial)")
    conds: list[tuple[str, dict[str, Any]]] = []
    for s in noise:
        conds.append((f"noise x{s:g}", {"noise": s}))
    for m in ir_models:
        extra = {"sensors.ir.model": m}
        if m == "table" and table:
            extra["sensors.ir.table_file"] = table
        conds.append((f"IR {m}", {"set": extra}))
    for n in robots:
        conds.append(("alone" if n == 1 else f"{n} robots", {"set": {"robots.count": n}}))
    for v in variants:
        try:
            conds.append((f"variant {v}", {"set": parse_set([v])}))
        except ConfigError as exc:
            raise ConfigError("--variant", v, exc.allowed) from None
    if not conds:
        raise ConfigError(
            "--noise",
            ",".join(map(str, noise)),
            "at least one condition: a noise scale, --ir-model, --robots or --variant",
        )
    score, higher = run.scenario.score_for(base)
    rows: list[dict[str, Any]] = []
    sets = [(label, genomes, False)]
    if baseline and run.scenario.baseline:
        sets.append(("baseline", genomes, True))
    # every condition's world is built once before any trial: a refused value (an
    # unknown IR model, a table that cannot be read) stops the command before the work
    plans, warnings = [], []
    for name, cond in conds:
        cfg0 = _condition_cfg(base, cond).replace(**{"run.seed": seed, "run.steps": steps})
        for _, g, is_base in sets:
            _trial_world(run, cfg0, g, is_base)
        # a key the condition sets that this run never reads
        lines = run.scenario.warnings(cfg0, list(cond.get("set", ())))
        warnings += [f"warning: {name}: {line}" for line in lines]
        plans.append((name, cfg0))
    dest = out or folder / "validation"
    held = [f for f in ("validation.csv", "summary.csv") if (dest / f).exists()]
    if held and not force:
        raise ConfigError(
            "--out",
            str(dest),
            f"another folder, or --force to replace the validation it already holds ({held[0]})",
        )
    made = make_folder(dest)
    if not quiet:  # after every refusal, so that a refused command prints its error alone
        for line in warnings:
            print(line, file=sys.stderr)
    wide = max(18, *(len(name) for name, _ in plans))
    try:
        for name, cfg0 in plans:
            for gname, g, is_base in sets:
                for t in range(trials):
                    cfg = cfg0.replace(**{"run.seed": seed + t})
                    res = _trial(run, cfg, g, steps, is_base)
                    rows.append(
                        {"genomes": gname, "condition": name, "trial": t, "seed": seed + t, **res}
                    )
                    if not quiet:
                        print(
                            f"  {gname:24s} {name:{wide}s} trial {t}: {score} = "
                            f"{res.get(score, math.nan):.4g}",
                            flush=True,
                        )
    except BaseException:
        for folder_made in reversed(made):
            with contextlib.suppress(OSError):
                folder_made.rmdir()  # only if still empty
        raise
    write_table(dest / "validation.csv", rows)
    summary = _summarise(rows, score, higher)
    write_table(dest / "summary.csv", summary)
    plotted = _plot(dest / "validation.png", summary, score, label)
    if not quiet:
        _print(summary, score, higher, dest, plotted, steps)
    return summary


def _summarise(rows: list[dict[str, Any]], score: str, higher: bool) -> list[dict[str, Any]]:
    out = []
    keys = [k for k in rows[0] if k not in ("genomes", "condition", "trial", "seed")]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["genomes"], r["condition"]), []).append(r)
    for (g, c), rs in groups.items():
        row: dict[str, Any] = {"genomes": g, "condition": c, "trials": len(rs)}
        for k in keys:
            v = np.array([r[k] for r in rs], dtype=float)
            known = v[~np.isnan(v)]
            if known.size == 0:  # undefined in every trial: NaN, without numpy's warning
                row[f"{k}:f_avg"] = row[f"{k}:f_min"] = row[f"{k}:sd"] = math.nan
                continue
            worst = known.min() if (higher or k != score) else known.max()
            row[f"{k}:f_avg"] = float(known.mean())
            row[f"{k}:f_min"] = float(worst)
            row[f"{k}:sd"] = _sd(v)
        out.append(row)
    return out


def _sd(v: np.ndarray) -> float:
    """Standard deviation over trials, exactly 0 when every trial gave the same value
    (numpy's two-pass formula leaves a rounding residue such as 3.9e-17 there)."""
    finite = v[np.isfinite(v)]
    if len(finite) == 0:
        return math.nan
    if finite.min() == finite.max():
        return 0.0
    return float(np.std(finite))


def _print(
    summary: list[dict[str, Any]], score: str, higher: bool, dest: Path, plotted: bool, steps: int
) -> None:
    worst = "worst" if higher else "worst (max)"
    print(
        f"\n{score} ({'higher' if higher else 'lower'} is better), internal performance, "
        f"over trials of {steps:,} steps:"
    )
    for s in summary:
        print(
            f"  {s['genomes']:24s} {s['condition']:18s} f_avg {s[score + ':f_avg']:.4g}  "
            f"{worst} {s[score + ':f_min']:.4g}  sd {s[score + ':sd']:.3g}  | internal "
            f"{s['internal_performance:f_avg']:.3f}"
        )
    files = [dest / "validation.csv", dest / "summary.csv"]
    print("written: " + ", ".join(map(str, files + ([dest / "validation.png"] if plotted else []))))
    if not plotted:
        print(NO_MATPLOTLIB.replace("plots:", "validation.png:"))


def _plot(path: Path, summary: list[dict[str, Any]], score: str, label: str) -> bool:
    """Write the score-by-condition plot; False (and nothing written) without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    conds = list(dict.fromkeys(s["condition"] for s in summary))
    fig, ax = plt.subplots(figsize=(max(5.5, 1.2 * len(conds) + 1.5), 3.5))  # legend right
    for k, (g, marker) in enumerate(((label, "o"), ("baseline", "s"))):
        xs, ys, es = [], [], []
        for i, c in enumerate(conds):
            s = next((s for s in summary if s["genomes"] == g and s["condition"] == c), None)
            if s is not None:
                xs.append(i + 0.1 * (k - 0.5))
                ys.append(s[score + ":f_avg"])
                es.append(s[score + ":sd"])
        if xs:
            ax.errorbar(xs, ys, yerr=es, fmt=marker, capsize=3, label=g)
    ax.set_xticks(range(len(conds)), conds, rotation=20, fontsize=8)
    ax.set_xlim(-0.6, len(conds) - 0.4)  # room around one condition's markers too
    ax.margins(y=0.1)  # a marker at the top or bottom of the range stays whole
    ax.set_ylabel(score, fontsize=8)
    ax.set_title("frozen genomes: mean and sd over trials", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # over no marker
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def _numbers(option: str, text: str, kind: type, allowed: str) -> list[Any]:
    """A comma-separated list of numbers of one option; errors name the option."""
    try:
        return [kind(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(option, text, allowed) from None


# ----------------------------------------------------------------------------- export


EXPORTED = ("controller.json", "controller.py")


def export(folder: Path, robot: int, out: Path, force: bool = False) -> Path:
    """Write ``controller.json`` and ``controller.py`` for one robot of a run.

    Raises:
        ConfigError: not a run folder, no such robot, ``out`` cannot be written, or it
            holds an export already and ``force`` is not set.
    """
    from embodied.controllers import make_controller
    from embodied.genome import genome_kind

    held = [f for f in EXPORTED if (out / f).exists()]
    if held and not force:
        raise ConfigError(
            "--out", str(out), f"another folder, or --force to replace the {held[0]} it holds"
        )
    run = load_run(folder)
    _, genomes = genome_set(run, "population", robot)
    cfg = run.cfg
    names = _input_names(run)
    ctrl = make_controller(cfg.controller, tuple(names))
    genes = (ctrl.fixed[0] if ctrl.kind == "braitenberg" else genomes[0]).tolist()
    scale = [RAW_SCALE.get(n.split("@")[0].rstrip("0123456789"), 1.0) for n in names]
    doc = {
        "format": 1,
        **ctrl.spec(),
        "params": ctrl.json_params(),
        "genes": genes,
        **(
            {"network": genome_kind(ctrl).describe(genomes[0])["network"]}
            if ctrl.kind == "neat"
            else {}
        ),
        "input_scale": scale,
        "input_offset": [0.0] * len(names),
        "output_scale": cfg.robot.max_speed,
        "output_units": "m/s (wheel speed); commands are in [-1, 1]",
        "input_units": "raw readings: IR and light as 10-bit counts (0..1023), others in [0, 1]",
        "robot": {k: v for k, v in cfg.robot.__dict__.items()},
        "run": {
            "folder": str(folder),
            "scenario": run.scenario.name,
            "robot": robot,
            "step": run.step,
            "seed": cfg.run.seed,
        },
    }
    make_folder(out)
    (out / "controller.json").write_text(json.dumps(doc, indent=2) + "\n")
    shutil.copyfile(Path(__file__).with_name("standalone.py"), out / "controller.py")
    return out


def _input_names(run: Run) -> list[str]:
    doc = json.loads((run.folder / "config.json").read_text())
    return list(doc["input_names"])


def validate_main(argv: Sequence[str]) -> int:
    p = Parser(
        prog="embodied validate",
        description="evaluate a run's evolved genomes frozen (no exchange, no mutation) in "
        "fresh worlds under changed conditions, beside the scenario's hand-designed baseline",
    )
    p.add_argument(
        "folder", metavar="RUN_DIR", type=path_arg, help="a finished or checkpointed run folder"
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--robot",
        type=int,
        help="give this robot's genome to every robot (default: each robot keeps its own)",
    )
    g.add_argument("--lineage", action="store_true", help="use the most common lineage")
    p.add_argument(
        "--trials", type=int, default=5, help="seeds per condition and genome set (default 5)"
    )
    p.add_argument(
        "--noise", default="1", help="noise scales, e.g. 0,1,2 (default 1: the run's noise)"
    )
    p.add_argument(
        "--ir-model", default="", help="other IR models, e.g. table,enki (default: none)"
    )
    p.add_argument(
        "--table",
        help="lookup table for --ir-model table (default: the real Khepera tables shipped "
        "in embodied/data/khepera-ir)",
    )
    p.add_argument(
        "--robots", default="", help="other robot counts, e.g. 1,20 (1: alone; default: none)"
    )
    p.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="one more condition: the run's configuration with this key changed "
        "(repeatable, one condition each), e.g. motors.noise_sd=0.1",
    )
    p.add_argument("--steps", type=int, help="steps per trial (default min(run, 3000))")
    p.add_argument("--seed", type=int, default=1000, help="seed of the first trial (default 1000)")
    p.add_argument(
        "--no-baseline", action="store_true", help="skip the hand-designed baseline's trials"
    )
    p.add_argument("--out", type=path_arg, help="where to write (default RUN_DIR/validation)")
    p.add_argument("--force", action="store_true", help="replace a validation in --out")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    a = p.parse_args(list(argv))
    try:
        if a.trials < 1:
            raise ConfigError("--trials", a.trials, "an integer >= 1")
        noise = _numbers("--noise", a.noise, float, "non-negative scales, e.g. 0,1,2")
        if any(not 0 <= x < math.inf for x in noise):
            raise ConfigError("--noise", a.noise, "finite non-negative scales, e.g. 0,1,2")
        if len(set(noise)) < len(noise):
            raise ConfigError("--noise", a.noise, "each scale once, e.g. 0,1,2")
        ir_models = [m for m in a.ir_model.split(",") if m]
        if len(set(ir_models)) < len(ir_models):
            raise ConfigError("--ir-model", a.ir_model, "each model once, e.g. table,enki")
        if a.table and "table" not in ir_models:
            raise ConfigError("--table", a.table, "used with --ir-model table")
        robots = _numbers("--robots", a.robots, int, "robot counts >= 1, e.g. 1,20")
        if any(x < 1 for x in robots) or len(set(robots)) < len(robots):
            raise ConfigError("--robots", a.robots, "robot counts >= 1, each once, e.g. 1,20")
        validate(
            a.folder,
            which="lineage" if a.lineage else "population",
            robot=a.robot,
            trials=a.trials,
            noise=noise,
            ir_models=ir_models,
            table=a.table,
            robots=robots,
            variants=a.variant,
            steps=a.steps,
            seed=a.seed,
            baseline=not a.no_baseline,
            out=a.out,
            quiet=a.quiet,
            force=a.force,
        )
    except ValueError as exc:
        if not isinstance(exc, ConfigError):
            exc = ConfigError("arguments", str(exc), "numbers where numbers are asked")
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def export_main(argv: Sequence[str]) -> int:
    p = Parser(
        prog="embodied export",
        description="export one robot's controller as controller.json + controller.py",
    )
    p.add_argument(
        "folder", metavar="RUN_DIR", type=path_arg, help="a finished or checkpointed run folder"
    )
    p.add_argument(
        "--robot", type=int, required=True, help="the robot whose genome to export (its id)"
    )
    p.add_argument(
        "--out", type=path_arg, required=True, help="folder for controller.json and controller.py"
    )
    p.add_argument("--force", action="store_true", help="replace an export already in --out")
    a = p.parse_args(list(argv))
    try:
        out = export(a.folder, a.robot, a.out, force=a.force)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out / 'controller.json'} and {out / 'controller.py'}")
    return 0
