#!/usr/bin/python3
"""Checks docs/manifest.schema.json against the manifest fixtures: every file in
tests/data/manifests/valid and invalid-semantic must validate (the latter hold
errors JSON Schema cannot express, which Marion's parser rejects), every file in
invalid must not. ManifestTest runs the C++ parser over the same files, so the
schema and the parser cannot drift apart."""
import json
import pathlib
import sys

import jsonschema

root = pathlib.Path(sys.argv[1])
schema = json.loads((root / "docs/manifest.schema.json").read_text())
jsonschema.Draft202012Validator.check_schema(schema)
validator = jsonschema.Draft202012Validator(schema)
fixtures = root / "tests/data/manifests"
failures = []
for folder, should_pass in (("valid", True), ("invalid-semantic", True), ("invalid", False)):
    files = sorted((fixtures / folder).glob("*.json"))
    if not files:
        failures.append(f"no fixtures in {folder}/")
    for path in files:
        try:
            document = json.loads(path.read_text())
            errors = list(validator.iter_errors(document))
        except json.JSONDecodeError as error:
            errors = [error]
        if should_pass and errors:
            failures.append(f"{folder}/{path.name}: schema rejects it: {errors[0]}")
        if not should_pass and not errors:
            failures.append(f"{folder}/{path.name}: schema accepts it")
        print(f"{folder}/{path.name}: {'valid' if not errors else 'invalid'}")
if failures:
    print("\n".join(failures), file=sys.stderr)
    sys.exit(1)
