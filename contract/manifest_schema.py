"""What a package's manifest.json must hold for the runner, the model API and the FMU
builder to read it: a JSON Schema of the entries they index, checked by ``jsonschema``
when a package is read (``manifest.read_manifest``). A manifest edited by hand (a
parameter's value made a string, a kernel's port without its shape, a joint list of
numbers) is refused naming the entry, never a KeyError or TypeError deep in a loader.

The schema says types and presence; whether the entries agree with each other (n with
the joints, the controller's config sizes) and with the C (each kernel's ports and work
sizes, asked of the compiled library) is checked where the package is loaded.
"""

from __future__ import annotations

from .schema_check import schema_problem

NUMBER = {"type": "number"}
NAME = {"type": "string", "minLength": 1}
COUNT = {"type": "integer", "minimum": 0}
MAYBE_NUMBER = {"type": ["number", "null"]}
WORK = {"type": "object", "required": ["arg", "iw", "res", "w"],
        "properties": {k: COUNT for k in ("arg", "iw", "res", "w")}}
PORT = {"type": "object", "required": ["name", "shape"],
        "properties": {"name": NAME, "shape": {"type": "array", "minItems": 2, "maxItems": 2,
                                               "items": COUNT}}}
PARAMETER = {"type": "object", "required": ["name", "value"],
             "properties": {"name": NAME, "value": NUMBER, "kind": {"type": "string"},
                            "formula": {"type": "string"}}}
# a base parameter: its value, and how the model API and the figures name it
BASE_PARAMETER = {**PARAMETER, "required": ["name", "value", "formula", "kind", "label"],
                  "properties": {**PARAMETER["properties"], "label": {"type": "string"}}}
PART = {"type": "object", "required": ["name", "inputs", "outputs", "work"],
        "properties": {"name": NAME, "inputs": {"type": "array", "items": NAME},
                       "outputs": {"type": "array", "items": NAME}, "work": WORK}}

MANIFEST_SCHEMA = {
    "type": "object",
    "properties": {
        "robot": NAME,
        "n": {"type": "integer", "minimum": 1},
        "task": {"type": "array", "minItems": 1, "items": NAME},
        "spec_sha256": {"type": "string", "pattern": "^[0-9a-f]{64}$"},
        "precision": {"enum": ["double", "float", "both"]},
        "joints": {"type": "array", "minItems": 1, "items": {
            "type": "object", "required": ["name", "type"],
            "properties": {
                "name": NAME, "type": {"enum": ["revolute", "prismatic"]},
                "torque_limit": MAYBE_NUMBER, "velocity_limit": MAYBE_NUMBER,
                "position_limits": {"anyOf": [{"type": "null"}, {
                    "type": "array", "minItems": 2, "maxItems": 2, "items": NUMBER}]}}}},
        "a_d": {"type": "array", "items": BASE_PARAMETER},
        "a_k": {"type": "array", "items": PARAMETER},
        "standard": {"type": "object", "additionalProperties": NUMBER},
        "payload": {"anyOf": [{"type": "null"}, {
            "type": "object", "required": ["mass", "position"],
            "properties": {"mass": NUMBER, "position": {
                "type": "array", "minItems": 3, "maxItems": 3, "items": NUMBER}}}]},
        "kernels": {"type": "array", "minItems": 1, "items": {
            "type": "object", "required": ["name", "inputs", "outputs", "work"],
            "properties": {"name": NAME, "float_name": NAME,
                           "inputs": {"type": "array", "items": PORT},
                           "outputs": {"type": "array", "items": PORT}, "work": WORK}}},
        "lanes": {"type": "object", "required": ["kernels"],
                  "properties": {"file": NAME, "kernels": {"type": "array", "items": NAME},
                                 "width": {"type": "integer", "minimum": 1}}},
        "controller": {"type": "object", "required": ["config_fields", "prefix"], "properties": {
            "config_fields": {"type": "array", "items": {
                "type": "object", "required": ["name", "count", "ctype"],
                "properties": {"name": NAME, "count": COUNT, "ctype": NAME,
                               "array": {"type": "boolean"}}}},
            "state_fields": {"type": "array", "items": {
                "type": "object", "required": ["name", "count", "ctype"],
                "properties": {"name": NAME, "count": COUNT, "ctype": NAME}}},
            "prefix": {"type": "object", "required": ["double"],
                       "properties": {"double": NAME, "float": NAME}},
            "kinds": {"type": "object", "additionalProperties": COUNT}}},
        "protocol": {"type": "object", "required": ["default_baud"], "properties": {
            "default_baud": {"type": "integer", "minimum": 1},
            "default_ts": {"type": "number", "exclusiveMinimum": 0},
            "max_payload": COUNT, "max_tx_payload": COUNT, "version": COUNT,
            "config_words": COUNT, "config_piece_words": {"type": "integer", "minimum": 1},
            "spec_hash32": COUNT,
            "payload_octets": {"type": "object", "additionalProperties": COUNT},
            "types": {"type": "object", "additionalProperties": COUNT},
            "counters": {"type": "array", "items": NAME}}},
        "plant_step": {"type": "object", "required": ["parts", "coulomb_friction"],
                       "properties": {
                           "coulomb_friction": {"type": "boolean"},
                           "increment_max": NUMBER, "stiff_max_step": MAYBE_NUMBER,
                           "substeps": {"type": "integer", "minimum": 1},
                           "parts": {"type": "object", "required": ["advance"],
                                     "additionalProperties": PART,
                                     "properties": {"advance": {**PART, "properties": {
                                         **PART["properties"],
                                         "max_period": {"type": "number",
                                                        "exclusiveMinimum": 0}}}}}}},
    },
}


def manifest_problem(manifest: object) -> str:
    """"" where ``manifest`` has the entries the readers read, else where and what."""
    return schema_problem(MANIFEST_SCHEMA, manifest)
