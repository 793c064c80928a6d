"""docs/make_odneat.py: the quick mode runs end to end and the verdict follows its rule."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("matplotlib")


def _module():
    spec = importlib.util.spec_from_file_location("make_odneat", ROOT / "docs" / "make_odneat.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_quick_mode_writes_the_page_the_row_and_the_figure(tmp_path):
    mo = _module()
    work, out = tmp_path / "work", tmp_path / "docs" / "odneat.md"
    assert mo.main(["--quick", "--work", str(work), "--out", str(out)]) == 0
    text = out.read_text()
    assert text.count("(Silva, Urbano, Correia & Christensen, Evolutionary Computation 2015)") == 1
    # two seeds of short runs: said to be a smoke test, and judged nothing
    assert "**Quick mode: a smoke test, not a result.**" in text
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and "(source)" not in ln]
    claims = [ln for ln in rows if ln.count(" | ") == 3 and ("20" in ln or "(same)" in ln)]
    assert claims and all(ln.endswith("| no verdict (quick mode, a smoke test) |") for ln in claims)
    assert not re.search(r"\bnan\b", text)  # an interval of one value is said in words
    assert "navigation, 4 robots x 600 steps" in text
    for arm in mo.ARMS:
        assert f"| {mo.LABEL[arm]} | 2 |" in text
    assert "| enabled connections (mean per robot) |" in text
    assert (out.parent / "figures" / "odneat-quick.png").stat().st_size > 10_000
    runs = sorted(p.parent.relative_to(work).as_posix() for p in work.glob("*/s*/summary.json"))
    assert runs == [f"{a}/s0{k}" for a in ("medea", "odneat", "pgta") for k in (1, 2)]
    cfg = (work / "odneat" / "s01" / "config.json").read_text()
    assert '"protocol": "odneat"' in cfg and '"kind": "neat"' in cfg
    assert '"protocol": "medea"' in (work / "medea" / "s01" / "config.json").read_text()
    out.write_text(text + "\n" + mo.NOTES + "\nour reading\n")
    assert mo.main(["--quick", "--work", str(work), "--out", str(out)]) == 0
    again = out.read_text()
    assert again.startswith(text) and again.endswith(mo.NOTES + "\nour reading\n")


def _data(mo, start, end, others=(0.5, 0.5, 0.5)):
    d = {a: {"runs": [{}], mo.SCORE: (list(others), list(others))} for a in mo.ARMS}
    d["odneat"] = {
        "runs": [{}],
        mo.SCORE: (start, end),
        "odneat_hidden": ([0, 0, 0], [1, 0, 1]),
        "odneat_connections": ([18, 18, 18], [19, 18, 20]),
    }
    return d


def test_verdict_rule():
    mo = _module()
    assert mo.verdict(_data(mo, [0.1, 0.2, 0.1], [0.8, 0.9, 0.85]))[0].startswith("reproduced")
    assert mo.verdict(_data(mo, [0.1, 0.9, 0.1], [0.9, 0.2, 0.3]))[0].startswith("partly")
    assert mo.verdict(_data(mo, [0.8, 0.9, 0.8], [0.1, 0.2, 0.1]))[0].startswith("not")
    _, why = mo.verdict(_data(mo, [0.1, 0.2, 0.1], [0.8, 0.9, 0.85]))
    assert "above" in why and "enabled connections" in why and "22 weights" in why
