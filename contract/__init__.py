"""The contract between ``generator`` and ``hil_runner``: what both sides must agree on.

- ``located``: one strict YAML loader with file:line messages, and the angle grammar;
- ``manifest``: the package manifest's schema version, controller kinds, safe modes,
  fault flags, struct layouts and the wire protocol's table;
- ``atomic``: directory writes that are all-or-nothing, with rollback;
- ``native``: compile C once (cache keyed on sources and flags, a lock for concurrent
  first builds) and call CasADi-convention kernels through ctypes.

Neither side imports the other; both import this.
"""
