"""Regenerate docs/scenarios.md from the scenario files: ``python docs/make_scenarios.py``.

The page is the docstring of each scenario plus its command lines and the keys it sets;
tests/test_scenarios.py fails when the committed page is out of date.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from embodied.config import describe, set_args
from embodied.scenario import registry

OUT = Path(__file__).with_name("scenarios.md")


def render() -> str:
    parts = [
        "# Scenarios\n",
        "Every scenario is a runnable script in `scenarios/` and a name for `embodied run`.",
        "Each runs with the options of the run contract (`--help`); `--list-config` lists",
        "every key with its default, unit and allowed range. This page is generated from the",
        "files by `python docs/make_scenarios.py`.\n",
    ]
    for name, sc in sorted(registry().items()):
        cfg = sc.config({})
        parts.append(f"## `{name}`\n")
        parts.append(f"*{sc.summary}*\n")
        parts.append(sc.doc.strip() + "\n")
        parts.append("Run it:\n")
        parts.append(
            f"```\npython scenarios/{name}.py\nembodied run {name} --robots 100 --seed 3\n```\n"
        )
        if sc.baseline:
            sets = set_args(sc.baseline)
            parts.append(f"Hand-designed baseline: `python scenarios/{name}.py {sets}`\n")
        parts.append("Keys this scenario sets (others keep the library defaults):\n")
        parts.append("| key | value |\n|---|---|")
        for k, v in sc.defaults.items():
            parts.append(f"| `{k}` | `{_toml(v)}` |")
        task_rows = [r for r in describe(cfg) if r[0].startswith("task.")]
        if task_rows:
            parts.append("\nTask keys:\n")
            parts.append("| key | default | unit | allowed | meaning |\n|---|---|---|---|---|")
            for k, v, unit, allowed, doc in task_rows:
                parts.append(f"| `{k}` | `{v}` | {unit} | {allowed} | {doc} |")
        parts.append("")
    return "\n".join(parts) + "\n"


def _toml(v: object) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, list | tuple):
        return "[" + ",".join(f'"{x}"' if isinstance(x, str) else str(x) for x in v) + "]"
    return str(v)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--check",
        action="store_true",
        help="write nothing; exit 1 if docs/scenarios.md is out of date",
    )
    a = p.parse_args(argv)
    text = render()
    if a.check:
        return 0 if OUT.read_text() == text else 1
    OUT.write_text(text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
