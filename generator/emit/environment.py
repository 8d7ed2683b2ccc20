"""The templates' environment, shared by every renderer of a package: strict (a missing
variable is an error), the templates read from the installed package data."""

from __future__ import annotations

from importlib import metadata, resources

import casadi as ca
import jinja2


def version() -> str:
    try:
        return metadata.version("manipgen")
    except metadata.PackageNotFoundError:  # running from a source tree
        return "0.1.0"


def _template(name: str) -> str:
    """A template's text from the installed package data (the top-level templates/ of
    a source tree is mapped to ``generator.templates`` in the wheel and in editable
    installs, see pyproject.toml)."""
    try:
        return resources.files("generator.templates").joinpath(name).read_text("utf-8")
    except (FileNotFoundError, ModuleNotFoundError):
        raise jinja2.TemplateNotFound(name) from None


def template_env() -> jinja2.Environment:
    # StrictUndefined: a missing variable is an error, never an empty string
    env = jinja2.Environment(loader=jinja2.FunctionLoader(_template),
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                             autoescape=False)
    env.filters["pyrepr"] = repr  # Python literals (None, floats at full precision)
    env.filters["sz"] = lambda x: max(1, int(x))  # C has no zero-length arrays
    return env


def work_sizes(fn: ca.Function) -> dict[str, int]:
    """The work arrays a CasADi-convention function needs."""
    return {"arg": fn.sz_arg(), "res": fn.sz_res(), "iw": fn.sz_iw(), "w": fn.sz_w()}
