"""docs/format.md is generated from the schema and up to date."""
from __future__ import annotations

from pathlib import Path

from mbsim.model import docs, schema as sch


def test_format_md_is_up_to_date():
    path = Path(__file__).parents[1] / "docs" / "format.md"
    assert path.read_text(encoding="utf-8") == docs.render(), (
        "docs/format.md is stale: run `python -m mbsim.model.docs > docs/format.md`")


def test_format_md_covers_every_key_and_unit():
    text = docs.render()
    assert text.startswith("<!-- DO NOT EDIT")
    for kind, q in sch.quantity_kinds().items():
        for unit in q["x-units"]:
            assert f"`{unit}`" in text
    for key in ("`mbsim`", "`gravity`", "`bodies.<name>.mass`", "`joints.<name>.at`",
                "`initial.<name>.position`", "`simulation.max_iterations`", "`output.every`",
                "`sections.<name>.record`"):
        assert key in text
