"""Bounds on a TOML file, checked before and after it is parsed (:func:`~.toml.load_toml`).

Python's TOML parser (``tomllib``) recurses once per level of nesting: 100,000 nested
inline tables, or a table header 50,000 keys deep, end in a ``RecursionError``; and it
holds the whole file and every value in memory. So, before parsing, the file's size is
held to :data:`MAX_TOML_BYTES` and a cheap scan of its text (strings and comments
skipped) bounds its nesting (headers' and keys' dotted parts, inline tables and arrays)
to :data:`MAX_TOML_DEPTH`; after parsing, every key is held to
:data:`~dobac_pin.exceptions.MAX_NAME_CHARS` and every string to
:data:`MAX_TOML_STRING` characters (a path's longest, ``PATH_MAX``). A run's settings
file is a few kilobytes, three levels deep.
"""

from __future__ import annotations

from ..exceptions import MAX_NAME_CHARS, ConfigError

#: The largest TOML file read [bytes].
MAX_TOML_BYTES = 2**20
#: The deepest nesting of tables, keys and arrays a TOML file may have.
MAX_TOML_DEPTH = 32
#: The longest string value [characters] (Linux's PATH_MAX).
MAX_TOML_STRING = 4096


def _string_end(text: str, i: int) -> int:
    """The index just past the string that starts at ``text[i]`` (a quote), or -1."""
    quote = text[i]
    delimiter = quote * 3 if text.startswith(quote * 3, i) else quote
    j = i + len(delimiter)
    while True:
        k = text.find(delimiter, j)
        if k < 0:
            return -1
        if quote == '"':  # a basic string: a quote after an odd run of backslashes is text
            slashes = len(text[j:k]) - len(text[j:k].rstrip("\\"))
            if slashes % 2:
                j = k + 1
                continue
        return k + len(delimiter)


def nesting_depth(text: str) -> int:
    """The deepest nesting of ``text`` (TOML), over-counted rather than under: a
    header's dotted keys, then each key's dotted parts below it, plus the inline tables
    and arrays open around it. Strings and comments are skipped; the text is not parsed."""
    worst, header, dots = 0, 0, 0
    stack: list[str] = []  # the open '[' and '{' of values
    in_key, in_header = True, False
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c in "\"'":
            end = _string_end(text, i)
            if end < 0:
                return worst  # unterminated: the parser's message says so
            i = end
            continue
        if c == "#":
            end = text.find("\n", i)
            i = n if end < 0 else end
            continue
        if c == "\n" and not stack:
            in_key, dots = True, 0
        elif c == "[" and in_key and not stack and not in_header:
            in_header, dots = True, 0
        elif c == "]" and in_header:
            if not text.startswith("]", i + 1):
                header, in_header, in_key = dots + 1, False, False
        elif c == "." and (in_key or in_header):
            dots += 1
            worst = max(worst, (0 if in_header else header) + dots + 1 + len(stack))
        elif c == "=" and in_key:
            worst = max(worst, header + dots + 1 + len(stack))
            in_key, dots = False, 0
        elif c in "[{" and not in_key:
            stack.append(c)
            worst = max(worst, header + len(stack))
            in_key, dots = c == "{", 0
        elif c in "]}" and stack:
            stack.pop()
        elif c == "," and stack and stack[-1] == "{":
            in_key, dots = True, 0
        i += 1
    return worst


def check_toml_text(path: str, size: int, read) -> str:
    """The text of the TOML file at ``path`` (``size`` bytes; ``read()`` gives its text),
    refused (ConfigError) if it is larger than :data:`MAX_TOML_BYTES` or nested deeper
    than :data:`MAX_TOML_DEPTH`, before any parser sees it."""
    if size > MAX_TOML_BYTES:
        raise ConfigError(
            "config",
            path,
            f"is {size:,} bytes, more than the {MAX_TOML_BYTES >> 20} MiB a settings file "
            "may have here",
        )
    text = read()
    depth = nesting_depth(text)
    if depth > MAX_TOML_DEPTH:
        raise ConfigError(
            "config",
            path,
            f"nests tables, keys or arrays {depth} deep, more than the {MAX_TOML_DEPTH} "
            "levels a settings file may have here",
        )
    return text


def check_toml_values(data, where: str = "config") -> None:
    """Refuse (ConfigError naming the key) a parsed TOML document with a key longer than
    :data:`~dobac_pin.exceptions.MAX_NAME_CHARS` or a string longer than
    :data:`MAX_TOML_STRING` characters (the document's depth is bounded already)."""
    if isinstance(data, dict):
        for key, value in data.items():
            if len(key) > MAX_NAME_CHARS:
                raise ConfigError(
                    where, key, f"is a key longer than the {MAX_NAME_CHARS} characters allowed"
                )
            check_toml_values(value, f"{where}.{key}" if where != "config" else key)
    elif isinstance(data, list):
        for value in data:
            check_toml_values(value, where)
    elif isinstance(data, str) and len(data) > MAX_TOML_STRING:
        raise ConfigError(
            where,
            data,
            f"is a string of {len(data):,} characters, more than the {MAX_TOML_STRING} "
            "a value may have here",
        )
