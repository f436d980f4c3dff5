"""MkDocs hook: list the optional pages ``model.md`` and ``ecosystem.md`` when they exist.

The navigation names only pages that exist (``mkdocs build --strict`` refuses a
missing one); these two are added at the end of it when present.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

OPTIONAL_PAGES = (("The plant model", "model.md"), ("Ecosystem", "ecosystem.md"))


def _listed(nav: Any) -> set[str]:
    out: set[str] = set()
    for item in nav or []:
        values = item.values() if isinstance(item, dict) else [item]
        for v in values:
            if isinstance(v, list):
                out |= _listed(v)
            elif isinstance(v, str):
                out.add(v)
    return out


def on_config(config: Any) -> Any:
    """Append each optional page that exists and is not yet in the navigation."""
    docs = Path(config["docs_dir"])
    nav = config.get("nav")
    if nav is None:
        return config
    listed = _listed(nav)
    for title, page in OPTIONAL_PAGES:
        if (docs / page).is_file() and page not in listed:
            nav.append({title: page})
    return config
