"""docs/make_selection.py: the quick mode runs end to end and the verdict follows its rule."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("matplotlib")


def _module():
    spec = importlib.util.spec_from_file_location(
        "make_selection", ROOT / "docs" / "make_selection.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_quick_mode_writes_the_page_the_row_and_the_figure(tmp_path):
    ms = _module()
    work, out = tmp_path / "work", tmp_path / "docs" / "selection.md"
    assert ms.main(["--quick", "--work", str(work), "--out", str(out)]) == 0
    text = out.read_text()
    assert "| claim (source) | our setting | our number | verdict |" in text
    # two seeds of short runs: said to be a smoke test, and judged nothing
    assert "**Quick mode: a smoke test, not a result.**" in text
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and "(source)" not in ln]
    claims = [ln for ln in rows if ln.count(" | ") == 3 and ("20" in ln or "(same)" in ln)]
    assert claims and all(ln.endswith("| no verdict (quick mode, a smoke test) |") for ln in claims)
    assert not re.search(r"\bnan\b", text)  # an interval of one value is said in words
    assert "navigation 4 robots x 600 steps, foraging 6 robots x 600 steps, 2 / 2 seeds" in text
    assert "end of every 100-step lifetime" in text and "400-step" not in text  # quick's own
    for sel in ("random (mEDEA)", "binary tournament", "rank", "best"):
        assert f"| {sel} | 2 |" in text
    assert (out.parent / "figures" / "selection-quick.png").stat().st_size > 10_000
    runs = sorted(p.parent.relative_to(work).as_posix() for p in work.glob("*/*/s*/summary.json"))
    assert len(runs) == 16 and runs[0] == "foraging/best/s01"
    # a second invocation finds every run finished and writes the same page
    out.write_text(text + "\n" + ms.NOTES + "\nour reading\n")
    assert ms.main(["--quick", "--work", str(work), "--out", str(out)]) == 0
    again = out.read_text()
    assert again.startswith(text) and again.endswith(ms.NOTES + "\nour reading\n")


def _data(ms, nav, fora):
    """Synthetic end values per selection (the score metric only) for the verdict."""
    data = {}
    for task, ends in (("navigation", nav), ("foraging", fora)):
        m = ms.TASKS[task]["score"]
        data[task] = {s: {m: ([0.0] * len(v), v), "runs": []} for s, v in ends.items()}
    return data


def test_verdict_rule():
    ms = _module()
    flat = {s: [1.0, 1.1, 0.9] for s in ms.SELECTIONS}
    up_small = {**flat, "best": [1.2, 1.3, 1.1]}  # +20 %, paired difference > 0
    up_big = {**flat, "best": [2.0, 2.2, 1.8]}  # +100 %
    assert ms.verdict(_data(ms, up_small, up_big))[0] == "reproduced"
    more_in_navigation = ms.verdict(_data(ms, up_big, up_small))[0]
    assert more_in_navigation.startswith("partly: best beats random in both")
    assert ms.verdict(_data(ms, flat, up_big))[0] == "partly: best beats random in foraging only"
    assert ms.verdict(_data(ms, flat, flat))[0].startswith("not reproduced")
