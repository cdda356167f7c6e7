"""``drnav schemas``: print the JSON Schema of every wire message (or of one, with ``--schema``)."""

from __future__ import annotations

import argparse
import json
import sys

from transport import messages


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--schema",
        metavar="NAME",
        help="only this message: a schema string (drnav.RobotState/1) or a class name (RobotState)",
    )
    parser.add_argument("--list", action="store_true", help="only list the schema strings, one a line")
    parser.add_argument("--indent", type=int, default=2, help="JSON indentation (default 2; 0 for one line)")


def _lookup(name: str) -> type[messages.WireMessage] | None:
    if name in messages.REGISTRY:
        return messages.REGISTRY[name].cls
    for spec in messages.REGISTRY.values():
        if spec.cls.__name__ == name or spec.cls.SCHEMA.split("/")[0] == name:
            return spec.cls
    return None


def run(args: argparse.Namespace) -> int:
    indent = args.indent if args.indent > 0 else None
    if args.list:
        for schema, spec in messages.REGISTRY.items():
            print(f"{schema}\t{spec.role}\t{spec.channel}")
        return 0
    if args.schema is not None:
        cls = _lookup(args.schema)
        if cls is None:
            known = ", ".join(spec.cls.__name__ for spec in messages.REGISTRY.values())
            sys.stderr.write(f"drnav schemas: error: unknown message {args.schema!r} (choose from {known})\n")
            return 2
        print(json.dumps(cls.model_json_schema(by_alias=True), indent=indent))
        return 0
    print(json.dumps(messages.json_schemas(), indent=indent))
    return 0
