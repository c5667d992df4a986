"""Check every internal link of a built HTML site: each relative href/src names a file that exists
and, with a #fragment, an id in that file. External links (a scheme such as https:, mailto:) are
listed, not followed: the check needs no network. ``python tools/check_doc_links.py docs/_build/html``
prints one line per broken link and exits 1 if there is any."""
from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if name in ("id", "name") and value:
                self.ids.add(value)
            elif name in ("href", "src") and value:  # anchors, images, scripts and stylesheets
                self.links.append(value)


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def broken_links(site: Path) -> tuple[list[str], int]:
    """(broken link descriptions, number of external links skipped)."""
    pages = {p: _parse(p) for p in site.rglob("*.html")}
    broken, external = [], 0
    for path, page in sorted(pages.items()):
        for link in page.links:
            parts = urlsplit(link)
            if parts.scheme or parts.netloc:
                external += 1
                continue
            target = (path.parent / unquote(parts.path)).resolve() if parts.path else path
            where = f"{path.relative_to(site)}: {link}"
            if not target.exists():
                broken.append(f"{where}: no file {target}")
                continue
            if parts.fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else _parse(target).ids
                if unquote(parts.fragment) not in ids:
                    broken.append(f"{where}: no id {parts.fragment!r} in {target.name}")
    return broken, external


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    site = Path(argv[0]).resolve()
    if not (site / "index.html").is_file():
        print(f"{site}: no index.html (build the site first)", file=sys.stderr)
        return 2
    broken, external = broken_links(site)
    for line in broken:
        print(line)
    print(f"internal links: {'all resolve' if not broken else f'{len(broken)} broken'} "
          f"({external} external links not followed)", file=sys.stderr)
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
