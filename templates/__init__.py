"""Jinja templates of the generated package (installed as generator.templates)."""
