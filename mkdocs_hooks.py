"""MkDocs hook: links from docs/ to the repository outside docs/, and the links of the top-level pages.

MkDocs only knows the pages under ``docs_dir``, so in strict mode it would reject ``../results/README.md``
although the file exists and the link works on the repository host. This hook checks every such link
against the checkout (a missing file, or a missing heading for a ``#anchor``, fails the build like a
missing page) and rewrites it to ``extra.source_url`` + the path when that is set, else to the file's
``file://`` URL. Before the build it checks the relative links of the Markdown files outside docs/ that
the site links to (README.md, results/README.md, results/engineering.md) the same way.
"""

from __future__ import annotations

import re
from pathlib import Path

from markdown.extensions.toc import slugify
from mkdocs.exceptions import PluginError

_LINK = re.compile(r"(\]\()([^)\s]+)(\))")
_HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$", re.M)
_CODE = re.compile(r"```.*?```", re.S)
OUTSIDE = ["README.md", "results/README.md", "results/engineering.md"]


def _anchors(path: Path) -> set[str]:
    """The heading anchors of a Markdown file (the slugs that MkDocs and the repository host give)."""
    return {slugify(re.sub(r"[`*]", "", h), "-") for h in _HEADING.findall(_CODE.sub("", path.read_text()))}


def _resolve(src: Path, target: str, root: Path) -> tuple[Path, str] | None:
    """The file a relative link of ``src`` names and its anchor; None for URLs and in-page anchors.
    Raises PluginError for a link to a missing file or heading, or out of the checkout."""
    if "://" in target or target.startswith(("#", "/", "mailto:")):
        return None
    path, _, anchor = target.partition("#")
    resolved = (src.parent / path).resolve()
    if root not in resolved.parents and resolved != root:
        raise PluginError(f"{src.relative_to(root)}: link {target!r} leaves the repository")
    if not resolved.exists():
        raise PluginError(f"{src.relative_to(root)}: link {target!r}: no file {resolved.relative_to(root)}")
    if anchor and resolved.suffix == ".md" and anchor not in _anchors(resolved):
        raise PluginError(f"{src.relative_to(root)}: link {target!r}: no heading #{anchor} in {path}")
    return resolved, anchor


def on_pre_build(config):
    root = Path(config["docs_dir"]).resolve().parent
    for name in OUTSIDE:
        src = root / name
        for m in _LINK.finditer(_CODE.sub("", src.read_text())):
            _resolve(src, m.group(2), root)


def on_page_markdown(markdown, page, config, files):
    docs = Path(config["docs_dir"]).resolve()
    root = docs.parent
    src = docs / page.file.src_uri
    base = (config.get("extra") or {}).get("source_url") or ""

    def fix(m: re.Match) -> str:
        target = m.group(2)
        path = target.partition("#")[0]
        inside = (src.parent / path).resolve()
        if "://" in target or target.startswith(("#", "/", "mailto:")) or docs in inside.parents or inside == docs:
            return m.group(0)  # a URL, or a page of the site: MkDocs checks it
        resolved, anchor = _resolve(src, target, root)
        rel = resolved.relative_to(root).as_posix()
        url = f"{base.rstrip('/')}/{rel}" if base else resolved.as_uri()
        return f"{m.group(1)}{url}{'#' + anchor if anchor else ''}{m.group(3)}"

    return _LINK.sub(fix, markdown)
