"""docs/make_monee.py: the quick mode runs end to end and the verdicts follow their rules."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("matplotlib")


def _module():
    spec = importlib.util.spec_from_file_location("make_monee", ROOT / "docs" / "make_monee.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_quick_mode_writes_the_page_the_rows_and_the_figure(tmp_path, monkeypatch):
    mm = _module()
    committed = (ROOT / "docs" / "monee.md").read_bytes()
    work, out = tmp_path / "work", tmp_path / "docs" / "monee.md"
    assert mm.main(["--quick", "--work", str(work), "--out", str(out)]) == 0
    text = out.read_text()
    assert text.count("(Haasdijk, Bredeche & Eiben, PLoS ONE 2014)") == 1
    # two seeds of short runs: said to be a smoke test, and judged nothing
    assert "**Quick mode: a smoke test, not a result.**" in text
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and "(source)" not in ln]
    claims = [ln for ln in rows if ln.count(" | ") == 3 and ("20" in ln or "(same)" in ln)]
    assert claims and all(ln.endswith("| no verdict (quick mode, a smoke test) |") for ln in claims)
    assert not re.search(r"\bnan\b", text)  # an interval of one value is said in words
    assert "foraging, 12 robots, red 5 / green 25 items per 20 robots, 600 steps" in text
    for name in ("MONEE (market)", "MONEE without market", "mEDEA (no task selection)"):
        assert text.count(f"| {name} | 2 |") == 3  # one table per setting
    for title in ("Dense (the MONEE setting)", "Sparse (arena side x 2)", "Split (red half"):
        assert f"### {title}" in text
    assert (out.parent / "figures" / "monee-quick.png").stat().st_size > 10_000
    runs = sorted(p.parent.relative_to(work).as_posix() for p in work.glob("**/summary.json"))
    conds = ("medea", "monee", "no_market")
    want = [f"{c}/s0{k}" for c in conds for k in (1, 2)]
    want += [f"{e}/{c}/s0{k}" for e in ("sparse", "split") for c in conds for k in (1, 2)]
    assert runs == sorted(want)
    cfg = (work / "no_market" / "s01" / "config.json").read_text()
    assert '"market": false' in cfg and '"protocol": "monee"' in cfg
    cfg = (work / "split" / "monee" / "s01" / "config.json").read_text()
    assert '"layout": "split"' in cfg and '"market": true' in cfg
    out.write_text(text + "\n" + mm.NOTES + "\nour reading\n")
    assert mm.main(["--quick", "--work", str(work), "--out", str(out)]) == 0
    again = out.read_text()
    assert again.startswith(text) and again.endswith(mm.NOTES + "\nour reading\n")
    monkeypatch.chdir(tmp_path)  # no --out: a smoke test leaves the committed page alone
    assert mm.main(["--quick", "--work", str(work), "--report-only"]) == 0
    assert (tmp_path / "runs" / "monee-quick" / "monee.md").read_text().startswith("# MONEE")
    assert (ROOT / "docs" / "monee.md").read_bytes() == committed


def _data(mm, items, active, balance, sparse_active=None):
    """Synthetic per-seed end values: setting -> condition -> measure -> values (every
    setting the same unless ``sparse_active`` is given)."""

    def one(act):
        return {
            c: {
                "runs": [{}],
                "items": items[c],
                "active": act[c],
                "balance": balance[c],
                "red": balance[c],
            }
            for c in mm.CONDITIONS
        }

    data = {k: one(active) for k in mm.SETTINGS}
    if sparse_active is not None:
        data["sparse"] = one(sparse_active)
    return data


def test_verdict_rules():
    mm = _module()
    same = {c: [1.0, 1.1, 0.9] for c in mm.CONDITIONS}
    more = {**same, "monee": [1.5, 1.7, 1.4]}
    high = {c: [0.9, 0.95, 0.92] for c in mm.CONDITIONS}
    lost = {**high, "monee": [0.5, 0.6, 0.55]}
    spread = {**same, "monee": [0.5, 0.6, 0.55], "no_market": [0.2, 0.25, 0.22]}
    v = mm.verdicts(_data(mm, more, high, spread))
    assert v["task"][0] == "reproduced" and v["market"][0] == "reproduced"
    v = mm.verdicts(_data(mm, more, lost, same))
    assert v["task"][0].startswith("partly") and v["market"][0].startswith("not")
    assert mm.verdicts(_data(mm, same, high, same))["task"][0].startswith("not reproduced")
    alive = {c: [1.0, 1.0, 1.0] for c in mm.CONDITIONS}  # nobody can die: viability untested
    v = mm.verdicts(_data(mm, more, alive, spread))
    assert v["task"][0].startswith("partly: viability is not tested")
    v = mm.verdicts(_data(mm, more, alive, spread, sparse_active=high))
    assert v["task"][0] == "reproduced"  # judged where robots can drop out
    v = mm.verdicts(_data(mm, more, alive, spread, sparse_active=lost))
    assert v["task"][0] == "partly: MONEE collects more, but loses viability in the sparse swarm"
    fewer_green = _data(mm, more, high, spread)
    for c in ("monee", "no_market"):  # balance up, scarce items not
        fewer_green["split"][c]["red"] = same[c]
    assert mm.verdicts(fewer_green)["market"][0].startswith("partly: the market evens")
    dense_only = _data(mm, more, alive, spread, sparse_active=high)
    dense_only["sparse"]["monee"]["items"] = same["monee"]
    v = mm.verdicts(dense_only)["task"][0]
    assert v.startswith("partly: MONEE collects more in the dense swarm")
    no_sparse = _data(mm, more, alive, spread)
    no_sparse["sparse"] = {c: {"runs": []} for c in mm.CONDITIONS}
    assert "nothing in this setting can kill it" in mm.verdicts(no_sparse)["task"][0]
