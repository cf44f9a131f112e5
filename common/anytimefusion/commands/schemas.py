"""``anytimefusion schemas``: write (or check) the JSON Schemas of the wire messages."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "schemas"
HELP = "regenerate the JSON Schemas of the wire messages (or --check that they are current)"

REGENERATE_HINT = "anytimefusion schemas"


def default_dir() -> Path:
    """``anytimefusion/schemas/`` inside the installed (editable) package."""
    import anytimefusion

    return Path(anytimefusion.__file__).resolve().parent / "schemas"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=Path, default=None, help="directory (default: the package's schemas/)"
    )
    parser.add_argument(
        "--docs",
        type=Path,
        default=None,
        help="also regenerate (or check) the field tables in this Markdown file (docs/messages.md)",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="write nothing; exit 1 if any file differs from the models",
    )


def drift(directory: Path) -> list[str]:
    """Problems between ``directory`` and the models: missing, stale or unexpected files."""
    from anytimefusion.io.messages.schema_gen import schema_files

    expected = schema_files()
    problems = []
    for name, text in expected.items():
        path = directory / name
        if not path.is_file():
            problems.append(f"{path}: missing")
        elif path.read_text(encoding="utf-8") != text:
            problems.append(f"{path}: differs from the models")
    if directory.is_dir():
        for path in sorted(directory.glob("*.json")):
            if path.name not in expected:
                problems.append(f"{path}: no message of that name")
    return problems


def write(directory: Path) -> list[Path]:
    """Write every schema file that is missing or stale; return those written."""
    from anytimefusion.io.messages.schema_gen import schema_files

    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in schema_files().items():
        path = directory / name
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
            written.append(path)
    return written


def docs_drift(doc: Path) -> list[str]:
    """Problems with the generated field tables in ``doc``."""
    from anytimefusion.io.messages.schema_gen import splice_field_tables

    if not doc.is_file():
        return [f"{doc}: missing"]
    text = doc.read_text(encoding="utf-8")
    try:
        current = splice_field_tables(text) == text
    except ValueError as exc:
        return [f"{doc}: {exc}"]
    return [] if current else [f"{doc}: field tables differ from the models"]


def run(args: argparse.Namespace) -> int:
    directory: Path = args.out or default_dir()
    doc: Path | None = args.docs
    if args.check:
        problems = drift(directory) + (docs_drift(doc) if doc else [])
        for p in problems:
            print(p, file=sys.stderr)
        if problems:
            hint = REGENERATE_HINT + (f" --docs {doc}" if doc else "")
            print(f"JSON Schemas are out of date; run `{hint}`", file=sys.stderr)
            return 1
        print(f"{directory}: all schemas current")
        return 0
    written = write(directory)
    if doc is not None:
        from anytimefusion.errors import ConfigError
        from anytimefusion.io.messages.schema_gen import splice_field_tables

        text = doc.read_text(encoding="utf-8") if doc.is_file() else ""
        try:
            new = splice_field_tables(text)
        except ValueError as exc:
            raise ConfigError(f"{doc}: {exc}") from exc
        if new != text:
            doc.write_text(new, encoding="utf-8")
            written.append(doc)
    for path in written:
        print(f"wrote {path}")
    stale = [p for p in drift(directory) if p.endswith("no message of that name")]
    for p in stale:
        print(f"warning: {p} (remove it if the message is gone)", file=sys.stderr)
    print(f"{directory}: {len(written)} schema file(s) written")
    return 0
