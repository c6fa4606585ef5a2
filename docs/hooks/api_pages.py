"""MkDocs hook: the API pages list the modules a subpackage has, whatever they are now.

An API page holds a line

    <!-- api-modules dobac_pin.control config base law ... -->

which this hook replaces, before the page is rendered, by one mkdocstrings block
(``::: dobac_pin.control.config`` ...) per module of that subpackage: first the modules
named on the line, in that order, then every other public module of the subpackage's
folder, alphabetically. A named module that no longer exists is left out (and logged),
so that the reference follows the package as it is renamed and split; a private module
(``_name``) appears only when it is named.
"""

import logging
import re
from pathlib import Path

log = logging.getLogger("mkdocs.hooks.api_pages")

_PLACEHOLDER = re.compile(r"^<!-- api-modules ([\w.]+)((?: \w+)*) -->$", flags=re.M)


def _modules(root: Path, package: str) -> list[str]:
    folder = root.joinpath(*package.split("."))
    return sorted(p.stem for p in folder.glob("*.py") if p.stem not in ("__init__", "__main__"))


def on_page_markdown(markdown, page, config, **kwargs):
    root = Path(config["config_file_path"]).parent

    def expand(match: re.Match) -> str:
        package, named = match[1], match[2].split()
        present = _modules(root, package)
        gone = [name for name in named if name not in present]
        if gone:
            log.info("%s: no module %s in %s", page.file.src_path, ", ".join(gone), package)
        order = [name for name in named if name in present]
        order += [name for name in present if name not in named and not name.startswith("_")]
        return "\n\n".join(f"::: {package}.{name}" for name in order)

    return _PLACEHOLDER.sub(expand, markdown)
