"""Load technician-edited YAML safely, keeping line numbers so errors point at file:line.

Only plain data is built (yaml.SafeLoader): nothing in a YAML file is ever executed. The loader
also refuses, before building anything, what would exhaust memory or the stack: files larger than
MAX_FILE_BYTES, nesting deeper than MAX_DEPTH, more than MAX_NODES nodes once aliases are expanded
("billion laughs"), recursive aliases, integers of more than MAX_INT_DIGITS digits, duplicate keys.
Real files are far inside these limits (the 16 h nightly procedure: 2 kB, 7 levels, 185 nodes).
"""

import re
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

MAX_FILE_BYTES = 1 << 20   # 1 MiB; a procedure or bench config is a few kB
MAX_DEPTH = 32             # nested mappings and lists; a step in two nested loops is 10 deep
MAX_NODES = 20_000         # YAML nodes, an alias counting as a copy of its anchor
MAX_INT_DIGITS = 30        # an integer literal longer than this is a typo (and slow to convert)

_INT_TAG = "tag:yaml.org,2002:int"
_FLOAT_TAG = "tag:yaml.org,2002:float"
_MERGE_TAG = "tag:yaml.org,2002:merge"
# YAML 1.2 reads 1e9 as a number; PyYAML (YAML 1.1) wants a dot (1.0e9) and would give the string "1e9".
_EXPONENT_FLOAT = re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")


class InputError(ValueError):
    """Bad input a person must fix; the message names the file, line and field."""


class _Refused(Exception):
    """A limit of the loader, raised where the parser stands (mark) and the field it is in (path)."""

    def __init__(self, mark: yaml.Mark, path: tuple, message: str):
        super().__init__(message)
        self.mark, self.path, self.message = mark, path, message


class _BoundedLoader(yaml.SafeLoader):
    """SafeLoader whose composer checks every limit while the node graph is still small."""

    def __init__(self, text: str):
        super().__init__(text)
        self._path: list = []                  # keys and indexes down to the node being composed
        self._expanded: dict[int, int] = {}    # id(node) -> its node count with aliases expanded
        self._open: set[str] = set()           # anchors whose node is still being composed

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node:
        event = self.peek_event()
        step = _path_step(parent, index)
        if isinstance(event, yaml.AliasEvent):
            if event.anchor in self._open:
                raise _Refused(event.start_mark, (*self._path, step),
                               f"alias *{event.anchor} refers to its own anchor (a recursive structure)")
            return super().compose_node(parent, index)
        if step is not None:
            self._path.append(step)
        if len(self._path) > MAX_DEPTH:
            raise _Refused(event.start_mark, tuple(self._path), f"nested deeper than {MAX_DEPTH} levels")
        if event.anchor is not None:
            self._open.add(event.anchor)
        node = super().compose_node(parent, index)
        self._open.discard(event.anchor)
        self._check(node)
        if step is not None:
            self._path.pop()
        return node

    def _check(self, node: yaml.Node) -> None:
        path = tuple(self._path)
        if isinstance(node, yaml.ScalarNode):
            size = 1
            digits = sum(c.isdigit() for c in node.value) if node.tag == _INT_TAG else 0
            if digits > MAX_INT_DIGITS:
                raise _Refused(node.start_mark, path, f"an integer of {digits} digits; at most {MAX_INT_DIGITS}")
        elif isinstance(node, yaml.SequenceNode):
            size = 1 + sum(self._expanded[id(item)] for item in node.value)
        else:
            size = 1 + sum(self._expanded[id(k)] + self._expanded[id(v)] for k, v in node.value)
            _refuse_duplicate_keys(node, path)
        if size > MAX_NODES:
            raise _Refused(node.start_mark, path, f"more than {MAX_NODES:,} YAML nodes with aliases expanded")
        self._expanded[id(node)] = size


_BoundedLoader.add_implicit_resolver(_FLOAT_TAG, _EXPONENT_FLOAT, list("-+0123456789"))


def _path_step(parent: yaml.Node | None, index: Any) -> Any:
    """The path element of a child: its list index, its key, or None at the root."""
    if isinstance(parent, yaml.SequenceNode):
        return index
    if isinstance(parent, yaml.MappingNode):
        if index is None:
            return "(key)"   # the key itself is being composed
        return index.value if isinstance(index, yaml.ScalarNode) else "(complex key)"
    return None


def _refuse_duplicate_keys(node: yaml.MappingNode, path: tuple) -> None:
    """YAML says keys are unique; PyYAML silently keeps the last. Refuse at the second one."""
    first_line: dict[str, int] = {}
    for key, _ in node.value:
        if not isinstance(key, yaml.ScalarNode) or key.tag == _MERGE_TAG:
            continue
        if key.value in first_line:
            raise _Refused(key.start_mark, path + (key.value,),
                           f"duplicate key (first given on line {first_line[key.value]})")
        first_line[key.value] = key.start_mark.line + 1


def _read_text(path: Path) -> tuple[bytes, str]:
    """The file's bytes and its UTF-8 text, refused with file:line when too large or not UTF-8."""
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise InputError(f"{path}: larger than {MAX_FILE_BYTES:,} bytes, the most a procedure or bench "
                         f"config may have (they are a few kB)")
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise InputError(f"{path}:1: encoding: UTF-16 text; save the file as UTF-8")
    try:
        return raw, raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        column = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise InputError(f"{path}:{line}: encoding: byte 0x{raw[exc.start]:02X} at column {column} is not "
                         f"UTF-8; save the file as UTF-8") from None


def _lines(node: yaml.Node, path: tuple, out: dict[tuple, int]) -> None:
    out[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            _lines(value, path + (key.value,), out)
            out[path + (key.value,)] = key.start_mark.line + 1  # the key's line, not its value's
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _lines(item, path + (i,), out)


def _field(path: tuple) -> str:
    return ".".join(str(p) for p in path) or "(document)"


class YamlDoc:
    """A parsed YAML document with the line of every mapping key and list item."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.raw, self.text = _read_text(self.path)
        loader = None
        try:
            loader = _BoundedLoader(self.text)   # its reader refuses control characters at once
            node = loader.get_single_node()
            self.data: Any = loader.construct_document(node) if node is not None else None
        except _Refused as exc:
            raise InputError(f"{self.path}:{exc.mark.line + 1}: {_field(exc.path)}: {exc.message}") from None
        except yaml.reader.ReaderError as exc:
            line = self.text.count("\n", 0, exc.position) + 1
            hint = " (a NUL: is the file UTF-16? save it as UTF-8)" if exc.character == 0 else ""
            raise InputError(f"{self.path}:{line}: encoding: character U+{exc.character:04X} is not allowed "
                             f"in a YAML file{hint}") from None
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            line = mark.line + 1 if mark else "?"
            # The problem line is where the parser noticed; the context says where the construct
            # it was reading began (an unclosed `{` is usually there, not on the problem line).
            context = (f" ({exc.context} that starts on line {exc.context_mark.line + 1})"
                       if exc.context and exc.context_mark and exc.problem_mark
                       and exc.context_mark.line != exc.problem_mark.line else "")
            raise InputError(f"{self.path}:{line}: YAML syntax error: {exc.problem}{context}") from None
        finally:
            if loader is not None:
                loader.dispose()
        self.line_of: dict[tuple, int] = {}
        if node is not None:
            _lines(node, (), self.line_of)

    def line(self, path: tuple) -> int | str:
        """Line of the deepest known prefix of `path` (pydantic locations can go below the YAML)."""
        for n in range(len(path), -1, -1):
            if tuple(path[:n]) in self.line_of:
                return self.line_of[tuple(path[:n])]
        return "?"

    def _in_document(self, loc: tuple, tags: frozenset) -> tuple:
        """A pydantic location without the union `tags` it inserts (`logger.scpi_daq.channels`: the
        kind of logger that was tried), so the field named is the one the file has."""
        path: tuple = ()
        for key in loc:
            if key in tags and path + (key,) not in self.line_of:
                continue
            path += (key,)
        return path

    def error(self, path: tuple, message: str) -> InputError:
        return InputError(f"{self.path}:{self.line(path)}: {_field(path)}: {message}")

    def validate(self, model: type[BaseModel], data: Any = None, prefix: tuple = (),
                 tags: frozenset = frozenset()) -> BaseModel:
        """Validate `data` (default: the whole document) against a pydantic model, errors at file:line;
        `tags`: the model's discriminated-union tags, left out of the fields named."""
        try:
            return model.model_validate(self.data if data is None else data)
        except ValidationError as exc:
            problems = []
            for err in exc.errors():
                loc = self._in_document(prefix + tuple(err["loc"]), tags)
                problems.append(str(self.error(loc, _expected(err))))
            raise InputError("\n".join(problems)) from None


def _expected(err: dict) -> str:
    if err["type"] == "extra_forbidden":
        return "unknown field"
    if err["type"] == "missing":
        return "required field is missing"
    if err["type"] == "value_error":   # our own validators: their sentence says it all
        return str(err["msg"]).removeprefix("Value error, ")
    got = err.get("input")
    shown = repr(got) if not isinstance(got, (dict, list)) else type(got).__name__
    return f"{err['msg']} (got {shown})"
