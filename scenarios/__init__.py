"""Shipped scenarios (installed as hil_runner.scenarios): paper.yaml and others."""
