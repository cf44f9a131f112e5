"""JSON Schemas of the public messages, generated from the models.

The checked-in files under ``anytimefusion/schemas/<MessageName>.json`` are the output of
:func:`schema_files`; ``anytimefusion schemas`` writes them and ``anytimefusion schemas
--check`` (run by the tests) fails when they drift from the models. They describe the wire
form: a MessagePack map whose keys are the properties; ``"format": "binary"`` strings are
MessagePack ``bin`` values (raw bytes, not text).
"""

from __future__ import annotations

import json
from typing import Any

from pydantic.json_schema import GenerateJsonSchema, JsonSchemaValue
from pydantic_core import core_schema

from anytimefusion.io.messages.models import MESSAGE_TYPES, Header

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


class _WireSchema(GenerateJsonSchema):
    """Marks bytes as MessagePack ``bin`` so readers in other languages know what to expect."""

    def bytes_schema(self, schema: core_schema.BytesSchema) -> JsonSchemaValue:
        out = super().bytes_schema(schema)
        out["format"] = "binary"
        out["x-msgpack"] = "bin"
        return out


def message_schema(model: type[Header]) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of one message as it appears on the wire."""
    schema = model.model_json_schema(
        by_alias=True, mode="serialization", schema_generator=_WireSchema
    )
    schema["$schema"] = JSON_SCHEMA_DIALECT
    schema["$id"] = f"https://anytimefusion.invalid/schemas/{model.__name__}.json"
    schema["x-schema-tag"] = model.SCHEMA
    return schema


def schema_text(model: type[Header]) -> str:
    """Stable text of :func:`message_schema`: sorted keys, 2-space indent, final newline."""
    return json.dumps(message_schema(model), indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def schema_files() -> dict[str, str]:
    """``{"<MessageName>.json": text}`` for every public message."""
    return {f"{m.__name__}.json": schema_text(m) for m in MESSAGE_TYPES}


# ------------------------------------------------------------------------------ field tables
HEADER_FIELDS = ("schema", "source", "seq", "stamp_ns", "received_ns")
DOCS_BEGIN = "<!-- BEGIN GENERATED FIELD TABLES (anytimefusion schemas --docs) -->"
DOCS_END = "<!-- END GENERATED FIELD TABLES -->"


def _type_text(prop: dict[str, Any]) -> str:
    if "$ref" in prop:
        return f"`{prop['$ref'].rsplit('/', 1)[-1]}`"
    if "anyOf" in prop:
        return " or ".join(_type_text(p) for p in prop["anyOf"])
    if "const" in prop:
        return f'`"{prop["const"]}"`'
    if "enum" in prop:
        return " \\| ".join(f'`"{e}"`' for e in prop["enum"])
    kind = prop.get("type")
    if kind == "array":
        if "prefixItems" in prop:
            return "[" + ", ".join(_type_text(p) for p in prop["prefixItems"]) + "]"
        return "list of " + _type_text(prop.get("items", {}))
    if kind == "object":
        values = prop.get("additionalProperties")
        return "map of string to " + _type_text(values) if isinstance(values, dict) else "map"
    if kind == "string" and prop.get("format") == "binary":
        return "bin"
    return {"null": "nil", "number": "float64", "integer": "int"}.get(str(kind), str(kind or "any"))


def _bounds(prop: dict[str, Any]) -> str:
    parts = []
    for key, sym in (("minimum", ">="), ("exclusiveMinimum", ">"), ("maximum", "<=")):
        for p in [prop, *prop.get("anyOf", [])]:
            if key in p and abs(p[key]) < 2**62:
                value = p[key]
                parts.append(f"{sym} {value}" if isinstance(value, int) else f"{sym} {value:g}")
    if "default" in prop and "const" not in prop:
        parts.append(f"default `{json.dumps(prop['default'])}`")
    return "; ".join(parts)


def _table(schema: dict[str, Any], skip: tuple[str, ...] = ()) -> list[str]:
    lines = ["| field | type | constraints | description |", "|---|---|---|---|"]
    for name, prop in schema["properties"].items():
        if name in skip:
            continue
        desc = prop.get("description", "").replace("|", "\\|")
        lines.append(f"| `{name}` | {_type_text(prop)} | {_bounds(prop)} | {desc} |")
    return lines


def field_tables() -> str:
    """Markdown tables of every message's fields (the generated part of ``docs/messages.md``)."""
    out = [DOCS_BEGIN, ""]
    parts: dict[str, dict[str, Any]] = {}
    for model in MESSAGE_TYPES:
        schema = model.model_json_schema(by_alias=True, mode="serialization")
        parts.update(schema.get("$defs", {}))
        out += [f'### {model.__name__} (`schema` = `"{model.SCHEMA}"`)', ""]
        out += [schema.get("description", ""), ""]
        out += ["Header fields, then:", ""]
        out += [*_table(schema, skip=HEADER_FIELDS), ""]
    out += ["### Parts used inside messages", ""]
    for name in sorted(set(parts) - {m.__name__ for m in MESSAGE_TYPES}):
        if "properties" not in parts[name]:
            continue  # e.g. JsonValue: any JSON value
        out += [f"#### {name}", "", parts[name].get("description", ""), ""]
        out += [*_table(parts[name]), ""]
    out.append(DOCS_END)
    return "\n".join(line.replace("\n", " ") for line in out) + "\n"


def splice_field_tables(doc_text: str) -> str:
    """``doc_text`` with the block between the generated-table markers replaced."""
    begin, end = doc_text.find(DOCS_BEGIN), doc_text.find(DOCS_END)
    if begin < 0 or end < begin:
        raise ValueError("the document has no generated-field-table markers")
    return doc_text[:begin] + field_tables() + doc_text[end + len(DOCS_END) + 1 :]
