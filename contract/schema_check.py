"""One JSON Schema check for the files the project reads back (a package's manifest, a
run's summary): the most relevant violation as "where: what", or ""."""

from __future__ import annotations


def schema_problem(schema: dict, document: object) -> str:
    """"" where ``document`` satisfies ``schema`` (JSON Schema 2020-12), else the path
    of the worst violation and jsonschema's words for it, cut to a line."""
    import jsonschema

    error = jsonschema.exceptions.best_match(
        jsonschema.Draft202012Validator(schema).iter_errors(document))
    if error is None:
        return ""
    where = "/".join(str(p) for p in error.absolute_path) or "the top level"
    return f"{where}: {error.message[:160]}"
