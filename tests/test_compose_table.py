"""docs/compose.md: every cell of the option table links to a test that exists."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "compose.md"


def entries():
    text = PAGE.read_text()
    body = text.split("<!-- compose-tests")[1].split("<!-- end compose-tests -->")[0]
    return text, dict(re.findall(r"^\* (T\d+): (.*?)(?=^\* T|\Z)", body, re.S | re.M))


def test_every_cell_names_an_existing_test_in_the_file_it_links():
    text, listed = entries()
    table = text.split("<!-- compose-tests")[0]
    cells = re.findall(r"\[(T\d+)\]\(\.\./([^)]+)\)", table)
    assert len(cells) == 21 and {t for t, _ in cells} == set(listed)
    for label, path in cells:
        named = re.findall(r"`(?:([\w/]+\.py)::)?(test_\w+)`", listed[label])
        assert named and named[0][0] == path, (label, path)
        current = path
        for file, name in named:
            current = file or current
            source = (ROOT / current).read_text()
            assert re.search(rf"^def {name}\(", source, re.M), (label, current, name)
