"""Documentation that states numbers keeps them in step with the code that uses them."""

import re

from solo_sim.plant.config import SOLO_ASSUMED

from .conftest import REPO


def test_every_assumed_solo_number_is_in_the_plant_doc_with_its_value():
    text = (REPO / "docs" / "solo-plant.md").read_text(encoding="utf-8")
    rows = {
        m["key"]: float(m["value"])
        for m in re.finditer(r"^\| `(?P<key>\w+)` \| (?P<value>[-+.\deE]+) \|", text, re.M)
    }
    assert rows == {k: float(v) for k, (v, _) in SOLO_ASSUMED.items()}


def test_every_test_named_in_the_reliability_table_exists():
    text = (REPO / "docs" / "reliability.md").read_text(encoding="utf-8")
    named = []
    for row in re.findall(r"^\|.*\|$", text, re.M):
        module = None
        for ref in re.findall(r"`(?:(test_\w+\.py)(?:::)?)?(test_\w+)?`", row.rsplit("|", 2)[1]):
            module = ref[0] or module
            if ref[1] and module:
                named.append((module, ref[1]))
    assert len(named) > 40
    missing = [
        f"{m}::{t}"
        for m, t in named
        if not re.search(rf"^def {t}\(", (REPO / "tests" / m).read_text(encoding="utf-8"), re.M)
    ]
    assert missing == []
