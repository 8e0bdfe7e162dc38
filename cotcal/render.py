"""Render LIGGGHTS decks from the Jinja templates in ``templates/`` (StrictUndefined)."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import jinja2

from cotcal.errors import RenderError

COMPLETION_MARKER = "COTCAL_RUN_COMPLETE"
TEMPLATE_DIR = Path(__file__).resolve().parent.parent / "templates"


def _fmt(value: float, digits: int = 10) -> str:
    """Numbers in decks: enough digits to be exact, stable text for hashing."""
    return f"{float(value):.{digits}g}"


def _environment(directory: str, **options) -> jinja2.Environment:
    """Templates in ``directory`` with cotcal's settings: undefined values are errors, lines kept
    as written, the ``f`` number filter and ``COMPLETION_MARKER``."""
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(directory), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True, **options)
    env.filters["f"] = _fmt
    env.globals["COMPLETION_MARKER"] = COMPLETION_MARKER
    return env


@functools.lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    return _environment(str(TEMPLATE_DIR))


def render_deck(template: str, context: dict[str, Any]) -> str:
    """Render ``templates/<template>`` with ``context``; every deck must print the marker."""
    try:
        text = environment().get_template(template).render(**context)
    except jinja2.UndefinedError as err:
        raise RenderError(f"template {template}: {err.message}; the deck needs this value") from None
    except jinja2.TemplateNotFound:
        raise RenderError(f"template {template} not found in {TEMPLATE_DIR}") from None
    except jinja2.TemplateSyntaxError as err:
        raise RenderError(f"template {template}, line {err.lineno}: {err.message}") from None
    if COMPLETION_MARKER not in text:
        raise RenderError(f"template {template} does not print {COMPLETION_MARKER}")
    return text


# ----------------------------------------------------------------------------- case-defined tests
@functools.lru_cache(maxsize=16)
def file_environment(directory: str) -> jinja2.Environment:
    """The environment of templates beside a case file (``{% include %}`` finds its neighbours);
    the same settings and filters as cotcal's own templates."""
    return _environment(directory, auto_reload=True)


def _template_line(err: BaseException, path: Path) -> str:
    """`, line N` of the template frame in a Jinja error's traceback (Jinja rewrites it so the
    template's own lines appear), or ''."""
    tb, line = err.__traceback__, None
    while tb is not None:
        if Path(tb.tb_frame.f_code.co_filename).name == path.name:
            line = tb.tb_lineno
        tb = tb.tb_next
    return f", line {line}" if line else ""


def check_template_file(path: Path, where: str) -> None:
    """Parse the template at ``path``; a syntax error is a RenderError naming ``where`` and the line."""
    path = Path(path)
    try:
        file_environment(str(path.parent)).get_template(path.name)
    except jinja2.TemplateSyntaxError as err:
        raise RenderError(f"{where}, line {err.lineno}: Jinja syntax error: {err.message}") from None


def render_file(path: Path, context: dict[str, Any], where: str) -> str:
    """Render the template at ``path`` (StrictUndefined); errors name ``where`` (file and key)."""
    path = Path(path)
    try:
        text = file_environment(str(path.parent)).get_template(path.name).render(**context)
    except jinja2.UndefinedError as err:
        raise RenderError(
            f"{where}{_template_line(err, path)}: {err.message}; the deck needs this value "
            "(a case value is {{ values.KEY }} with KEY in the section's [values] table; the "
            "variables cotcal passes are listed in cotcal.vtests.custom.deck_context)") from None
    except jinja2.TemplateNotFound as err:
        raise RenderError(f"{where}: template {err.name} not found beside {path}") from None
    except jinja2.TemplateSyntaxError as err:
        raise RenderError(f"{where}, line {err.lineno}: Jinja syntax error: {err.message}") from None
    except (jinja2.TemplateError, TypeError, ValueError, ArithmeticError) as err:
        raise RenderError(f"{where}{_template_line(err, path)}: {type(err).__name__}: {err}") from None
    if COMPLETION_MARKER not in text:
        raise RenderError(f"{where}: the deck does not print {COMPLETION_MARKER}; end it with "
                          f"print \"{{{{ COMPLETION_MARKER }}}}\"")
    return text
