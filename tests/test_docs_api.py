"""Every public module of coaxflow has a page in the API reference (docs/api/*.rst).

The reference source lists the modules in ``autosummary`` directives; this test reads that source
(not the built site), so it needs no Sphinx.  A module is public when no part of its dotted name
starts with ``_``.
"""

from __future__ import annotations

import pkgutil
import re
from pathlib import Path

import coaxflow

API_DIR = Path(__file__).resolve().parents[1] / "docs" / "api"
_ENTRY = re.compile(r"^\s+(coaxflow(?:\.\w+)*)\s*$")


def public_modules() -> set[str]:
    names = {"coaxflow"}
    for info in pkgutil.walk_packages(coaxflow.__path__, "coaxflow."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.add(info.name)
    return names


def autosummary_entries(text: str) -> set[str]:
    """The names listed in the ``.. autosummary::`` directives of one reST source."""
    entries, inside = set(), False
    for line in text.splitlines():
        if line.startswith(".. autosummary::"):
            inside = True
            continue
        if inside and line.strip() and not line.startswith(" "):
            inside = False
        if inside and not line.strip().startswith(":"):
            match = _ENTRY.match(line)
            if match:
                entries.add(match.group(1))
    return entries


def documented_modules() -> set[str]:
    sources = [p for p in API_DIR.glob("*.rst")]
    assert sources, f"no API reference source in {API_DIR}"
    return set().union(*(autosummary_entries(p.read_text(encoding="utf-8")) for p in sources))


def test_every_public_module_has_a_page():
    missing = sorted(public_modules() - documented_modules())
    assert not missing, f"public modules without a page in docs/api/*.rst: {missing}"


def test_the_reference_lists_no_module_that_does_not_exist():
    stale = sorted(documented_modules() - public_modules())
    assert not stale, f"docs/api/*.rst lists modules that are not public modules of coaxflow: {stale}"


def test_the_walk_finds_the_known_modules():
    # the check above is only as good as the walk: it must see nested packages and skip private modules
    found = public_modules()
    assert {"coaxflow.config", "coaxflow.models.finite", "coaxflow.solvers.fast", "coaxflow.sweep.engine"} <= found
    assert not any(part.startswith("_") for name in found for part in name.split("."))


def test_the_reader_sees_an_entry_and_ignores_options():
    text = ".. autosummary::\n   :toctree: generated\n\n   coaxflow.config\n\nProse coaxflow.fake\n"
    assert autosummary_entries(text) == {"coaxflow.config"}


def test_the_configuration_page_lists_every_key_of_the_schema():
    # docs/_ext/coaxflow_schema.py renders the guide's key tables from the JSON schema at build time
    import importlib.util

    from coaxflow.config import Config

    path = API_DIR.parent / "_ext" / "coaxflow_schema.py"
    spec = importlib.util.spec_from_file_location("coaxflow_schema_ext", path)
    ext = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ext)
    schema = Config.model_json_schema(by_alias=True)
    text = ext.render(schema)
    for name, definition in schema["$defs"].items():
        assert f"({name})" in text
        for key in definition.get("properties", {}):
            assert f"| `{key}` |" in text, f"{name}.{key} missing from the configuration page"
    for table in schema["properties"]:
        assert f"[{table}]" in text
