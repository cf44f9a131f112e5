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

from anytimefusion.messages.models import MESSAGE_TYPES, Header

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
