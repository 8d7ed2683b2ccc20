"""What a run's summary.json must hold for the readers of run folders (compare's tables,
figures and claims; identify; calibrate) to read it: a JSON Schema, checked by the
``jsonschema`` library when a folder is loaded, so that a summary that was edited or
damaged is refused naming the field, never a KeyError in a table.

Its arrays' lengths depend on the run: ``m`` task coordinates, ``n`` joints (where the
summary says its joints; older runs do not), the parameters of its truth.
"""

from __future__ import annotations

from contract.schema_check import schema_problem

NUMBER = {"type": "number"}
MAYBE_NUMBER = {"type": ["number", "null"]}


def _vector(length: int | None) -> dict:
    out: dict = {"type": "array", "items": NUMBER}
    if length is not None:
        out.update(minItems=length, maxItems=length)
    return out


def summary_schema(m: int, n: int | None) -> dict:
    """The schema of a run of ``m`` task coordinates and ``n`` joints (None: any)."""
    task, joints = _vector(m), _vector(n)
    return {
        "type": "object",
        # a run of a whole second or more has its tables' last column
        "if": {"properties": {"average": {"type": "object", "minProperties": 1}}},
        "then": {"required": ["final_position_error"],
                 "properties": {"final_position_error": NUMBER}},
        "required": ["generator", "controller", "mode", "precision", "robot", "scenario",
                     "ts", "task", "per_second", "average", "faults", "diverged", "truth"],
        "properties": {
            **{k: {"type": "string"} for k in ("generator", "controller", "mode",
                                                "precision", "robot", "scenario", "label")},
            "ts": {"type": "number", "exclusiveMinimum": 0},
            "task": {"type": "array", "minItems": 1, "items": {"type": "string"}},
            "joint_types": {"type": "array", "items": {"type": "string"}},
            "per_second": {"type": "array", "items": {
                "type": "object", "required": ["t", "task_error", "torque", "position_error"],
                "properties": {"t": {"type": "integer"}, "task_error": task,
                               "torque": joints, "position_error": NUMBER}}},
            "windows": {"type": "array", "items": {
                "type": "object",
                "required": ["from", "to", "mean_position_error", "max_position_error",
                             "mean_task_error", "mean_torque"],
                "properties": {"from": NUMBER, "to": NUMBER, "mean_position_error": NUMBER,
                               "max_position_error": NUMBER, "mean_task_error": task,
                               "mean_torque": joints}}},
            # empty where the run was shorter than a second
            "average": {"anyOf": [{"type": "object", "maxProperties": 0}, {
                "type": "object", "required": ["task_error", "position_error", "torque"],
                "properties": {"task_error": task, "position_error": NUMBER,
                               "torque": joints}}]},
            "faults": {"type": "object", "additionalProperties": {
                "type": "object", "required": ["steps"],
                "properties": {"steps": {"type": "integer", "minimum": 0}}}},
            "diverged": {"type": "object", "required": ["diverged"],
                         "properties": {"diverged": {"type": "boolean"}},
                         # a diverged run says when and why
                         "if": {"properties": {"diverged": {"const": True}},
                                "required": ["diverged"]},
                         "then": {"required": ["time", "reason"],
                                  "properties": {"time": NUMBER,
                                                 "reason": {"type": "string"}}}},
            "interrupted": {"type": "object",
                            "properties": {"interrupted": {"type": "boolean"},
                                           "reason": {"type": "string"}},
                            "if": {"properties": {"interrupted": {"const": True}},
                                   "required": ["interrupted"]},
                            "then": {"required": ["reason"]}},
            "truth": {"type": "object",
                      "properties": {"a_d": _vector(None), "a_k": _vector(None)}},
            **{k: MAYBE_NUMBER for k in (
                "final_position_error", "mean_position_error", "rms_position_error_5_10",
                "mean_position_error_every_step", "final_orientation_error",
                "real_time_factor", "wall_time", "simulated", "duration")},
            "rms_position_error_window": {"anyOf": [{"type": "null"}, {
                "type": "object", "required": ["from", "to", "value"],
                "properties": {"from": NUMBER, "to": NUMBER, "value": MAYBE_NUMBER}}]},
            "max_torque": joints,
            "torque_limits": joints,
            "trajectory_axes": {"type": "array", "minItems": 2, "maxItems": 3,
                                "items": {"type": "integer", "minimum": 0,
                                          "maximum": m - 1}},
        },
    }


def summary_problem(summary: object) -> str:
    """"" where ``summary`` has what the readers read, else where and what is wrong."""
    m, n = 1, None
    if isinstance(summary, dict):
        task, joints = summary.get("task"), summary.get("joint_types")
        m = max(1, len(task)) if isinstance(task, list) else 1
        n = len(joints) if isinstance(joints, list) else None
    return schema_problem(summary_schema(m, n), summary)
