"""The YAML of a bag's ``metadata.yaml`` and QoS profiles, the text rosbags writes, at less cost.

rosbags dumps ``metadata.yaml`` (twice: the file and the MCAP metadata record) and each
connection's offered QoS profiles with ruamel.yaml's safe dumper in block style; ruamel's pure
Python emitter is most of a short headless run's fixed cost (``BENCHMARKS.md``).
:func:`dump_yaml` writes the same text for the documents a bag holds: mappings (keys sorted, as
ruamel sorts them), sequences (indentless under a key), integers, booleans, None, and strings of
printable ASCII, plain or single-quoted, folded at ruamel's width of 80 columns as ruamel folds
them. Any other content (a string that needs double quotes, a line break, a non-ASCII character, a
long key, an empty or nested sequence item) goes to ruamel itself, the call rosbags makes.
``test/test_recording.py`` compares both on fixed and random documents.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Mapping
from io import StringIO

__all__ = ['dump_yaml']

_WIDTH = 80
"""ruamel's default best width [columns]."""

_MAX_KEY = 128
"""ruamel's longest simple key [characters]: longer keys are written as ``? key``."""

_PRINTABLE = re.compile(r'[\x20-\x7e]*\Z')
_BLOCK_INDICATORS = re.compile(
    r"(?:---|\.\.\.)|[#,\[\]{}&*!|>'\"%@`]|[?:\-](?: |\Z)|.*?(?:: |:\Z| #)", re.DOTALL)
"""What forbids a plain block scalar (ruamel's ``analyze_scalar``, ASCII without line breaks):
a document marker or an indicator first, ``:`` before a space or at the end, `` #``."""

_SPACES = re.compile('( +)')


class _Unsupported(Exception):
    """Content :func:`dump_yaml` leaves to ruamel."""


def _ruamel(data) -> str:
    from ruamel.yaml import YAML

    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    stream = StringIO()
    yaml.dump(data, stream)
    return stream.getvalue()


@functools.cache
def _resolver():
    from ruamel.yaml import YAML

    return YAML(typ='safe').resolver


def _is_str(text: str) -> bool:
    """Whether ruamel reads ``text`` unquoted as a string (not a number, bool, null, date)."""
    from ruamel.yaml.nodes import ScalarNode

    resolver = _resolver()
    return (resolver.resolve(ScalarNode, text, (True, False))
            == resolver.resolve(ScalarNode, text, (False, True)))


class _Emitter:
    """Block-style YAML text and the current column, as ruamel's emitter writes it."""

    def __init__(self) -> None:
        self.parts: list[str] = []
        self.column = 0
        self._seen: set[int] = set()

    def collection(self, data) -> None:
        """Note a mapping or sequence written: ruamel writes one met twice as an alias."""
        if id(data) in self._seen:
            raise _Unsupported
        self._seen.add(id(data))

    def write(self, text: str) -> None:
        self.parts.append(text)
        self.column += len(text)

    def indent(self, indent: int) -> None:
        self.parts.append('\n' + ' ' * indent)
        self.column = indent

    def scalar(self, value, indent: int, space: bool, split: bool = True) -> None:
        """A scalar after an indicator (``space``: the indicator wants a space after it).

        Continuation lines of a folded scalar start at ``indent``.
        """
        if value is None:
            text, quoted = 'null', False
        elif value is True or value is False:
            text, quoted = 'true' if value else 'false', False
        elif type(value) is int:
            text, quoted = str(value), False
        elif type(value) is str:
            text, quoted = value, self._quoted(value)
        else:
            raise _Unsupported
        if quoted:
            self._single_quoted(text, indent, space, split)
        else:
            self._plain(text, indent, space, split)

    @staticmethod
    @functools.lru_cache(maxsize=4096)
    def _quoted(text: str) -> bool:
        """Whether ruamel single-quotes ``text`` (plain otherwise; _Unsupported: neither)."""
        if not _PRINTABLE.match(text):
            raise _Unsupported
        if text and text[0] != ' ' and text[-1] != ' ' \
                and not _BLOCK_INDICATORS.match(text) and _is_str(text):
            return False
        if "'" in text:   # ruamel double-quotes it
            raise _Unsupported
        return True

    def _plain(self, text: str, indent: int, space: bool, split: bool) -> None:
        if space:
            self.write(' ')
        if ' ' not in text:   # one word
            if len(text) + self.column > _WIDTH and self.column > indent:
                self.indent(indent)
            self.write(text)
            return
        for part in _SPACES.split(text):
            if part[:1] == ' ':
                if len(part) == 1 and self.column >= _WIDTH and split:
                    self.indent(indent)
                else:
                    self.write(part)
            else:   # a word: one longer than the line left gets a line of its own
                if len(part) + self.column > _WIDTH and self.column > indent:
                    self.indent(indent)
                self.write(part)

    def _single_quoted(self, text: str, indent: int, space: bool, split: bool) -> None:
        self.write(" '" if space else "'")
        at = 0
        for part in _SPACES.split(text):
            if part[:1] == ' ' and len(part) == 1 and self.column > _WIDTH and split \
                    and at != 0 and at + 1 != len(text):
                self.indent(indent)
            elif part:
                self.write(part)
            at += len(part)
        self.write("'")

    def key(self, key, indent: int) -> None:
        if type(key) is not str or not key or len(key) >= _MAX_KEY \
                or indent + len(key) + 2 >= _WIDTH:
            raise _Unsupported
        self.scalar(key, indent, False, split=False)
        self.write(':')

    def mapping(self, data: Mapping, indent: int, inline: bool) -> None:
        """The items of ``data`` at ``indent``; the first one on the current line if ``inline``."""
        self.collection(data)
        for i, key in enumerate(sorted(data)):
            if i or not inline:
                self.indent(indent)
            self.key(key, indent)
            self.value(data[key], indent)

    def value(self, value, indent: int) -> None:
        """The value of a key at ``indent``."""
        if isinstance(value, (dict, list)) and not value:
            self.write(' {}' if isinstance(value, dict) else ' []')
        elif isinstance(value, dict):
            self.mapping(value, indent + 2, inline=False)
        elif isinstance(value, list):
            self.sequence(value, indent)
        else:
            self.scalar(value, indent + 2, True)

    def sequence(self, items: list, indent: int, inline: bool = False) -> None:
        """``- item`` lines at ``indent``; the first one on the current line if ``inline``."""
        self.collection(items)
        for i, item in enumerate(items):
            if i or not inline:
                self.indent(indent)
            self.write('- ')
            if isinstance(item, dict) and item:
                self.mapping(item, indent + 2, inline=True)
            elif isinstance(item, (dict, list)):
                raise _Unsupported
            else:
                self.scalar(item, indent + 2, False)


def dump_yaml(data) -> str:
    """``data`` as rosbags writes it (ruamel.yaml safe dumper, block style): the YAML text.

    Parameters
    ----------
    data : dict or list
        A document of mappings, sequences, integers, booleans, None and strings.

    Returns
    -------
    str
        The text ruamel.yaml writes, ending in a newline.
    """
    if isinstance(data, (dict, list)) and not data:
        return '{}\n' if isinstance(data, dict) else '[]\n'
    emitter = _Emitter()
    try:
        if isinstance(data, dict):
            emitter.mapping(data, 0, inline=True)
        elif isinstance(data, list):
            emitter.sequence(data, 0, inline=True)
        else:
            raise _Unsupported
    except (_Unsupported, RecursionError):
        return _ruamel(data)
    return ''.join(emitter.parts) + '\n'
