"""The example arms shipped with codegen (``codegen examples``)."""
