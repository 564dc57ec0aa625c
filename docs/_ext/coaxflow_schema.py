"""Sphinx hook: write the configuration-key tables of the user guide from coaxflow's JSON schema.

At ``builder-inited`` the schema that ``coaxflow schema`` prints (``Config.model_json_schema``) is
rendered as Markdown tables into ``guide/_generated/config-keys.md``, which
``guide/configuration.md`` includes; the tables therefore follow the code and cannot drift.
"""

from __future__ import annotations

import json
from pathlib import Path

GENERATED = Path("guide") / "_generated" / "config-keys.md"


def _ref_name(ref: str) -> str:
    return ref.rsplit("/", 1)[-1]


def _type(prop: dict) -> str:
    """A short type for one schema property."""
    if "const" in prop:
        return f"`{json.dumps(prop['const'], ensure_ascii=False)}`"
    if "enum" in prop:
        return " / ".join(f"`{json.dumps(v, ensure_ascii=False)}`" for v in prop["enum"])
    if "anyOf" in prop:
        parts = [_type(p) for p in prop["anyOf"] if p.get("type") != "null"]
        optional = any(p.get("type") == "null" for p in prop["anyOf"])
        return " or ".join(parts) + (" or unset" if optional else "")
    if "$ref" in prop:
        return _ref_name(prop["$ref"])
    kind = prop.get("type", "any")
    if kind == "array":
        if "prefixItems" in prop:
            return "[" + ", ".join(_type(p) for p in prop["prefixItems"]) + "]"
        if "items" in prop:
            return f"list of {_type(prop['items'])}"
    return str(kind)


def _range(prop: dict) -> str:
    """The bounds the schema states, in interval notation."""
    items = [prop] + [p for p in prop.get("anyOf", []) if p.get("type") != "null"]
    for p in items:
        lo = p.get("minimum", p.get("exclusiveMinimum", p.get("ge", p.get("gt"))))
        hi = p.get("maximum", p.get("exclusiveMaximum", p.get("le", p.get("lt"))))
        if lo is None and hi is None:
            continue
        left = "(" if ("exclusiveMinimum" in p or "gt" in p) else "["
        right = ")" if ("exclusiveMaximum" in p or "lt" in p) else "]"
        return f"{left}{'−∞' if lo is None else lo}, {'∞' if hi is None else hi}{right}"
    return ""


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _default(prop: dict, required: bool) -> str:
    if required:
        return "required"
    if "default" not in prop:
        return ""
    value = prop["default"]
    if value is None:
        return "unset"
    if isinstance(value, dict):
        return "(table)"
    return f"`{json.dumps(value, ensure_ascii=False)}`"


def _table(title: str, definition: dict) -> list[str]:
    lines = [f"### {title}", ""]
    if definition.get("description"):
        lines += [_cell(definition["description"]).replace("``", "`"), ""]
    lines += ["| key | type | range | default | meaning |", "| --- | --- | --- | --- | --- |"]
    required = set(definition.get("required", []))
    for key, prop in definition.get("properties", {}).items():
        desc = _cell(prop.get("description", "")).replace("``", "`")
        lines.append(f"| `{key}` | {_cell(_type(prop))} | {_range(prop)} | {_cell(_default(prop, key in required))} | {desc} |")
    return lines + [""]


def render(schema: dict) -> str:
    """Markdown for every table of the configuration schema: the top level, then each ``$defs`` entry."""
    defs = schema.get("$defs", {})
    lines = ["<!-- generated at build time by docs/_ext/coaxflow_schema.py; do not edit -->", ""]
    top = schema.get("properties", {})
    lines += ["| table | type |", "| --- | --- |"]
    for key, prop in top.items():
        if "oneOf" in prop:
            kinds = prop.get("discriminator", {}).get("mapping", {})
            text = "one of: " + ", ".join(f"`kind = \"{k}\"` ({_ref_name(v)})" for k, v in kinds.items())
        else:
            text = _type(prop)
        lines.append(f"| `[{key}]` | {_cell(text)} |")
    lines.append("")
    titles = {}
    for key, prop in top.items():
        if "$ref" in prop:
            titles[_ref_name(prop["$ref"])] = f"[{key}]"
        for kind, ref in prop.get("discriminator", {}).get("mapping", {}).items():
            titles[_ref_name(ref)] = f'[{key}] kind = "{kind}"'
    for name in [n for n in titles if n in defs] + [n for n in defs if n not in titles]:
        lines += _table(f"{titles.get(name, name)} ({name})", defs[name])
    return "\n".join(lines)


def write_keys(app) -> None:
    from coaxflow.config import Config

    text = render(Config.model_json_schema(by_alias=True))
    target = Path(app.srcdir) / GENERATED
    target.parent.mkdir(parents=True, exist_ok=True)
    if not target.exists() or target.read_text(encoding="utf-8") != text:
        target.write_text(text, encoding="utf-8")


def setup(app):
    app.connect("builder-inited", write_keys)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
