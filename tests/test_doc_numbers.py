"""Every number of the docs this checks comes from the code as it is: the generated blocks
(§8 of docs/analytic_model.md, the tables of docs/analysis.md, the designs of docs/design.md,
the seeded campaign of docs/campaign.md), the numbers marked <!-- check: KEY --> in the README
and the docs, and the summary table of docs/species_sources.md against models/drosophila.toml.
The designs and their runs are computed once per session (pyfmu.doc_design's caches)."""
import math
import re
from pathlib import Path

import pytest

from pyfmu import doc_numbers, load_species

ROOT = Path(__file__).resolve().parent.parent
DOCS = doc_numbers.CHECKED_DOCS


@pytest.mark.parametrize("doc,name", [(doc, name) for doc, blocks in doc_numbers.BLOCKS.items() for name in blocks])
def test_generated_blocks_are_the_code_s(doc, name):
    """§8 of docs/analytic_model.md and the tables of docs/analysis.md are what the code gives."""
    text = (ROOT / doc).read_text()
    begin, end = doc_numbers.markers(name)
    inside = text.split(begin, 1)[1].split(end, 1)[0]
    assert inside.strip() == doc_numbers.BLOCKS[doc][name]().strip(), \
        f"{doc}: block {name} is stale: run python3 -m pyfmu.doc_numbers --write"


def marked_numbers():
    out = []
    for name in DOCS:
        for key, number in doc_numbers.marked_numbers((ROOT / name).read_text()):
            out.append((name, key, number))
    return out


def test_the_docs_mark_the_fit_and_the_analytic_numbers():
    keys = {key for _, key, _ in marked_numbers()}
    assert {"fit.file.analytic_paper_percent", "fit.file.fmu_percent", "fit.unfitted.analytic_paper_percent",
            "fit.unfitted.fmu_percent", "analytic.h2_share_Mq_percent"} <= keys
    assert any(doc == "README.md" and key.startswith("fit.unfitted") for doc, key, _ in marked_numbers())


@pytest.mark.parametrize("doc,key,shown", marked_numbers())
def test_marked_number_equals_the_code(doc, key, shown):
    try:
        value = doc_numbers.value(key)
    except KeyError:
        pytest.fail(f"{doc}: unknown key {key}")
    decimals = len(shown.split(".")[1]) if "." in shown else 0
    number = float(shown.replace("−", "-"))
    assert abs(value - number) <= 0.5 * 10 ** -decimals + 1e-12, f"{doc}: {key} is {value}, shown {shown}"


def test_design_and_campaign_carry_no_record_notice_and_are_generated():
    """docs/design.md and docs/campaign.md have their numbers from the code: blocks and marks,
    and no notice that they are a record of an older run."""
    for doc in ("docs/design.md", "docs/campaign.md"):
        text = (ROOT / doc).read_text()
        assert "not regenerated" not in text and "a record" not in text
        for name in doc_numbers.BLOCKS[doc]:
            begin, end = doc_numbers.markers(name)
            assert begin in text and end in text, (doc, name)
    assert len([k for d, k, _ in marked_numbers() if d == "docs/design.md"]) >= 20


def test_write_rewrites_a_marked_number_at_its_precision(monkeypatch):
    """--write puts the key's value into a marked number at the decimals shown, with the doc's
    minus sign (a stale number is what it fixes)."""
    monkeypatch.setattr(doc_numbers, "value", {"k.a": 12.3456, "k.b": -0.5, "k.c": 7.0}.__getitem__)
    text = "x 99.99<!-- check: k.a --> mm, y −3.0°<!-- check: k.b -->, n 2<!-- check: k.c -->"
    assert doc_numbers.rewrite_marked(text) == "x 12.35<!-- check: k.a --> mm, y −0.5°<!-- check: k.b -->, n 7<!-- check: k.c -->"


UNITS = {"mg": 1e-6, "mm": 1e-3, "°": math.pi / 180, "Hz": 1.0, "kg m²": 1.0, "kg m⁻³": 1.0, "m s⁻²": 1.0, "": 1.0}


def test_species_sources_summary_matches_the_species_file():
    """The summary table's value column, in its units, against models/drosophila.toml (to
    the digits printed)."""
    sp = load_species("drosophila")
    text = (ROOT / "docs" / "species_sources.md").read_text()
    table = text.split("## Summary", 1)[1].split("\n\n", 2)[1]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in table.splitlines()[2:]]
    checked = set()
    for quantity, value, *_ in rows:
        names = [n.strip() for n in quantity.split("/")]
        shown = [v.strip() for v in value.split("/")]
        for name, cell in zip(names, shown * len(names) if len(shown) == 1 else shown):
            m = re.fullmatch(r"([\d.]+(?:e-?\d+)?)\s*(.*)", cell.split(" (")[0])
            assert m, (quantity, value)
            number, unit = m.groups()
            expected = sp.values.get(name)
            if expected is None:
                from pyfmu.analytic import r3_hat
                assert name == "r3_hat"
                expected = r3_hat(sp.r1_hat, sp.r2_hat)
            digits = len(number.split("e")[0].split(".")[1]) if "." in number else 0
            mantissa_scale = 10 ** int(number.split("e")[1]) if "e" in number else 1.0
            tolerance = 0.5 * 10 ** -digits * mantissa_scale * UNITS[unit]
            if unit == "°":
                tolerance = max(tolerance, math.radians(0.5))
            assert abs(float(number) * UNITS[unit] - expected) <= tolerance * 1.0001, (name, cell, expected)
            checked.add(name)
    assert {"mass", "hinge_height", "aoa_down", "aoa_up", "frequency", "stroke_amplitude"} <= checked
