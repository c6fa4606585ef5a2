"""MkDocs hook: read the package's plain-prose docstrings as prose.

1. The docstrings write reStructuredText roles, ``:class:`X``` (and :func:, :mod:,
   :meth:, :data:, :attr:, :exc:, :obj:). Rendered as Markdown they leave a literal
   ``:class:`` before the code span; the prefix is removed, the code span kept.
2. A formula such as ``10 [1 - cos(3.14 t)] [1 - exp(-t)]`` reads to Markdown as a
   reference-style link, which the autorefs plugin then tries (and fails) to resolve as
   a cross-reference. Such "references" whose target cannot be a Python identifier
   (it holds spaces or parentheses) are turned back into the text they were written as,
   before autorefs resolves the page's references. Real cross-references are untouched.
3. A placeholder such as ``DIR/<run>.html`` in prose reads to Markdown as an HTML tag,
   which a browser would hide. A bare tag whose name is no HTML element (``<run>``,
   ``</run>``) is escaped so that it shows as written.
"""

import html as _html
import re

_ROLE = re.compile(r":(?:class|func|mod|meth|data|attr|exc|obj):(?=<code)")
_AUTOREF = re.compile(r"<autoref (?P<attrs>[^>]*)>(?P<title>.*?)</autoref>", flags=re.DOTALL)
_IDENTIFIER = re.compile(r'identifier="(?P<id>[^"]*)"')
_NOT_A_NAME = re.compile(r"[\s()]")
_BARE_TAG = re.compile(r"<(/?)([A-Za-z][\w-]*)>")
_HTML = set(
    """
a abbr address area article aside audio b base bdi bdo blockquote body br button canvas
caption cite code col colgroup data datalist dd del details dfn dialog div dl dt em embed
fieldset figcaption figure footer form h1 h2 h3 h4 h5 h6 head header hgroup hr html i
iframe img input ins kbd label legend li link main map mark menu meta meter nav noscript
object ol optgroup option output p param picture pre progress q rp rt ruby s samp script
search section select slot small source span strong style sub summary sup table tbody td
template textarea tfoot th thead time title tr track u ul var video wbr svg path g use
autoref
""".split()
)


def _restore(match: re.Match) -> str:
    found = _IDENTIFIER.search(match["attrs"])
    if found is None:
        return match[0]
    target = _html.unescape(found["id"])
    if not _NOT_A_NAME.search(target):
        return match[0]  # a real cross-reference: autorefs resolves it
    return f"[{match['title']}] [{_html.escape(target)}]"


def _escape_bare(match: re.Match) -> str:
    if match[2].lower() in _HTML:
        return match[0]
    return f"&lt;{match[1]}{match[2]}&gt;"


def on_page_content(html, **kwargs):
    html = _ROLE.sub("", html)
    html = _AUTOREF.sub(_restore, html)
    return _BARE_TAG.sub(_escape_bare, html)
