"""docs/config-reference.md is generated from the typed schemas; it must match the code."""

from ampbench.commands import config_reference
from tests.conftest import REPO

REFERENCE = REPO / "docs" / "config-reference.md"


def test_committed_reference_is_up_to_date():
    assert REFERENCE.is_file(), (
        "regenerate: python -m ampbench.commands.config_reference > docs/config-reference.md"
    )
    committed = REFERENCE.read_text()
    assert committed == config_reference.render(), (
        "docs/config-reference.md is out of date: "
        "python -m ampbench.commands.config_reference > docs/config-reference.md"
    )


def test_reference_names_every_key_of_every_schema():
    """The generator itself must not drop a field: every dataclass field appears as a row."""
    import dataclasses

    from ampbench.composition import schema

    text = config_reference.render()
    for cls in [schema.Config, *(c for g in schema._GROUP_SCHEMAS.values() for c in g.values())]:
        for f in dataclasses.fields(cls):
            assert f"`{f.name}`" in text or f".{f.name}`" in text, f"{cls.__name__}.{f.name} missing"
