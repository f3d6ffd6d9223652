"""The README is a short front page that starts with the two set-up commands; the docs
pages it and the site's nav name exist; every scenario field is documented where the
site's field page reads it (cobra_drake.config.fields, from schema.py's comments)."""

import dataclasses as dc
import re

import yaml
from conftest import REPO_ROOT

from cobra_drake.config.fields import field_docs, scenario_fields

README = REPO_ROOT / "README.md"
DOCS = REPO_ROOT / "docs"


def test_readme_is_a_short_front_page():
    lines = README.read_text().splitlines()
    assert len(lines) < 150, f"README.md has {len(lines)} lines: move detail into docs/"


def test_readme_starts_with_the_two_setup_commands():
    lines = README.read_text().splitlines()
    assert lines[0].startswith("# ")
    body = [line for line in lines[1:] if line.strip()]
    assert body[:4] == ["```", "make demo", "make test", "```"], body[:4]


def test_readme_links_to_docs_pages_that_exist():
    links = re.findall(r"\]\((docs/[^)#]+)", README.read_text())
    assert links, "the README points to no documentation page"
    for link in links:
        assert (REPO_ROOT / link).exists(), link


def nav_pages(items) -> list[str]:
    found = []
    for item in items:
        for value in item.values() if isinstance(item, dict) else [item]:
            if isinstance(value, list):
                found += nav_pages(value)
            elif isinstance(value, str) and value.endswith(".md"):
                found.append(value)
    return found


def test_every_docs_page_is_in_the_nav_and_every_nav_page_exists():
    config = yaml.safe_load((REPO_ROOT / "mkdocs.yml").read_text())
    nav = set(nav_pages(config["nav"]))
    generated = {"index.md"}  # tools/docs_hooks.py writes it from README.md
    written = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    assert written - nav == set(), "pages missing from mkdocs.yml's nav"
    assert nav - written - generated == set(), "nav entries without a page"


def documented(doc: str) -> bool:
    """A doc says something: at least two words (a unit alone is not a doc)."""
    return len(re.findall(r"[A-Za-z]{3,}", doc)) >= 2


def test_every_scenario_field_has_a_doc():
    missing = [f.path for f in scenario_fields() if not documented(f.doc)]
    assert not missing, (
        "fields without a doc (a comment on the field's line or just above it in "
        f"cobra_drake/config/schema.py): {missing}"
    )


def test_field_docs_are_read_from_comments_and_strings():
    @dc.dataclass
    class Example:
        # Above the field,
        # over two lines.
        a: float = 1.0  # on its line
        b: int = 2
        c: str = "x"
        """A string below it."""
        d: list[float] = dc.field(
            default_factory=list  # inside the field's call
        )

    docs = field_docs(Example)
    assert docs == {
        "a": "Above the field, over two lines. on its line",
        "b": "",
        "c": "A string below it.",
        "d": "inside the field's call",
    }
    assert not documented(docs["b"])


def test_every_group_and_list_of_groups_is_walked():
    paths = {f.path for f in scenario_fields()}
    for expected in ("model.actuator.drive", "contact.paper.k1", "kicks[].magnitude"):
        assert expected in paths
    assert "maneuver.commands[].at" in paths


def test_optional_groups_and_new_fields_are_picked_up():
    # What the other branches add (e.g. environment.terrain) appears without any change
    # to the generator: nested groups, optional groups and lists of groups.
    @dc.dataclass
    class Inner:
        height: float = 0.1  # m, the bump's height above the plane

    @dc.dataclass
    class Outer:
        terrain: Inner | None = None  # the bumps, or none
        inner: Inner = dc.field(default_factory=Inner)

    fields = {f.path: f for f in scenario_fields(Outer)}
    assert fields["terrain"].type_name == "Inner | None"
    assert fields["terrain"].default == "None"
    assert fields["terrain.height"].doc == "m, the bump's height above the plane"
    assert fields["inner.height"].default == "0.1"


def test_every_test_the_docs_name_exists():
    """Every `test_<file>.py::<function>` a docs page names (the physics-checks table's
    "test" column, the pages' notes; abbreviated names ending in "..." aside) is a test
    function in tests/, and every row of the physics-checks table names at least one."""
    named = set()
    for page in DOCS.glob("*.md"):
        named |= set(re.findall(r"(test_\w+\.py)::(test_\w+)(?!\w|\.\.\.)", page.read_text()))
    assert named
    for file, function in sorted(named):
        path = REPO_ROOT / "tests" / file
        assert path.exists(), file
        assert re.search(rf"^def {function}\(", path.read_text(), re.M), f"{file}::{function}"
    table = (DOCS / "physics-checks.md").read_text().split("| check | tolerance |")[1]
    rows = [r for r in table.split("\n\n")[0].splitlines()[2:] if r.startswith("|")]
    assert len(rows) > 30
    for row in rows:
        assert re.search(r"test_\w+\.py", row.rsplit("|", 2)[-2]), row
