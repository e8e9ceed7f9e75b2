"""mkdocs hook: the site's home page is the README itself, its links made relative to docs/.

``docs/index.md`` holds only a pointer here, so the README is written once; ``mkdocs build --strict``
then checks the README's links as the home page's (a link the site cannot resolve fails the build).
"""
from __future__ import annotations

import re
from pathlib import Path


def on_page_markdown(markdown: str, page, config, files) -> str:
    """The README with ``](docs/`` links made site-relative, for the home page; every other page as it is."""
    if page.file.src_uri != "index.md":
        return markdown
    readme = Path(config.config_file_path).parent / "README.md"
    return re.sub(r"\]\(docs/", "](", readme.read_text(encoding="utf-8"))
