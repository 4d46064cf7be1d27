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
