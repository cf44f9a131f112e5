"""The checked-in JSON Schemas match the models, and real payloads validate against them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jsonschema
import msgpack
import pytest
from anytimefusion.commands import schemas as cmd
from anytimefusion.io.messages import MESSAGE_TYPES, encode
from anytimefusion.io.messages.schema_gen import schema_files
from hypothesis import HealthCheck, given, settings
from msg_strategies import MESSAGE_STRATEGIES


def test_checked_in_schemas_match_the_models() -> None:
    problems = cmd.drift(cmd.default_dir())
    assert not problems, (
        "JSON Schemas drifted from the models; run `anytimefusion schemas` and commit "
        "common/anytimefusion/schemas/:\n" + "\n".join(problems)
    )


def test_docs_field_tables_match_the_models() -> None:
    doc = Path(__file__).resolve().parents[3] / "docs" / "messages.md"
    if not doc.is_file():
        pytest.skip("docs/messages.md is not part of this installation")
    problems = cmd.docs_drift(doc)
    assert not problems, (
        "docs/messages.md field tables drifted; run "
        "`anytimefusion schemas --docs docs/messages.md`: " + "; ".join(problems)
    )


def test_generation_is_stable() -> None:
    assert schema_files() == schema_files()
    for name, text in schema_files().items():
        assert (
            json.dumps(json.loads(text), indent=2, sort_keys=True, ensure_ascii=False) + "\n"
            == text
        ), name


def test_command_writes_and_checks(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parser = __import__("argparse").ArgumentParser()
    cmd.add_arguments(parser)
    assert cmd.run(parser.parse_args(["--check", "--out", str(tmp_path)])) == 1
    assert "run `anytimefusion schemas`" in capsys.readouterr().err
    assert cmd.run(parser.parse_args(["--out", str(tmp_path)])) == 0
    assert cmd.run(parser.parse_args(["--check", "--out", str(tmp_path)])) == 0
    (tmp_path / "NavMsg.json").write_text("{}\n")
    (tmp_path / "Gone.json").write_text("{}\n")
    assert cmd.run(parser.parse_args(["--check", "--out", str(tmp_path)])) == 1
    err = capsys.readouterr().err
    assert "NavMsg.json: differs" in err and "Gone.json: no message" in err


def _jsonable(value: Any) -> Any:
    """What a JSON validator sees of a MessagePack value: bin -> string placeholder."""
    if isinstance(value, bytes):
        return "<bin>"
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_jsonable(v) for v in value]
    return value


@pytest.mark.parametrize("cls", MESSAGE_TYPES, ids=lambda c: c.__name__)
def test_payloads_validate_against_checked_in_schema(cls: type) -> None:
    schema = json.loads((cmd.default_dir() / f"{cls.__name__}.json").read_text())
    validator = jsonschema.Draft202012Validator(schema)

    @settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(MESSAGE_STRATEGIES[cls])
    def check(msg: Any) -> None:
        validator.validate(_jsonable(msgpack.unpackb(encode(msg))))

    check()
