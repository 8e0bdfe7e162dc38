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


@functools.lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATE_DIR)),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["f"] = _fmt
    env.globals["COMPLETION_MARKER"] = COMPLETION_MARKER
    return env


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
