"""Stage: the link to a controller that runs elsewhere. The wire protocol
(``protocol``: COBS, CRC-16, the message table of ``contract.manifest``), transports,
fault injection and the controller behind a link (``remote``), the host firmware on a
pseudo-terminal (``hostfw``), libFuzzer on the firmware's receive path (``fuzz``) and
the config as C for a firmware that boots configured (``config_export``). Builds on the
loop stage's compiled bindings; a ``RemoteController`` is a controller any loop steps.
"""
