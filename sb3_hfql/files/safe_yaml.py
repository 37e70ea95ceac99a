"""YAML (and JSON, a subset of YAML) read with limits, for files that may come from anyone.

PyYAML's ``safe_load`` constructs no Python objects beyond plain data, but it still follows
any number of aliases (a few hundred bytes can expand into an exponential amount of work for
whoever walks the result) and nests as deep as the text asks. :func:`load_yaml` refuses a
document larger than ``max_bytes``, with more than ``max_aliases`` aliases, nested deeper
than ``max_depth``, or whose aliases add more than ``max_alias_nodes`` nodes when expanded
(counted on the node graph, without expanding it; a recursive alias is refused too), with a
ValueError that names the limit, before building the data.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml

MAX_YAML_BYTES = 1_000_000
MAX_YAML_ALIASES = 64
MAX_YAML_DEPTH = 64
# Nodes that expanding the aliases adds to a document: aliases of aliases multiply (42 aliases in
# 707 bytes took 20 s to walk); 100,000 is far more than writing out a few shared lists needs.
MAX_YAML_ALIAS_NODES = 100_000


class _LimitedSafeLoader(yaml.SafeLoader):
    """SafeLoader that counts aliases and nesting while it composes the node graph."""

    def __init__(self, stream: str, max_aliases: int, max_depth: int):
        super().__init__(stream)
        self.max_aliases, self.max_depth = max_aliases, max_depth
        self.aliases_seen, self.depth = 0, 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self.aliases_seen += 1
            if self.aliases_seen > self.max_aliases:
                raise _LimitExceeded(f"more than {self.max_aliases} aliases (*name)")
        self.depth += 1
        try:
            if self.depth > self.max_depth:
                raise _LimitExceeded(f"nesting deeper than {self.max_depth} levels")
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1


class _LimitExceeded(Exception):
    pass


# YAML 1.1 (PyYAML) reads 1e-3 and -1e308 as strings; read them as the numbers they are (YAML 1.2).
_LimitedSafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def expanded_size(node: yaml.Node, limit: int) -> int:
    """How many nodes the graph under ``node`` has once every alias is expanded (a shared node
    counts each time it is reached), computed once per node; stops past ``limit``.

    :raises _LimitExceeded: a recursive alias (a node inside itself), or more than ``limit`` nodes
    """
    sizes: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(node, False)]
    while stack:
        current, done = stack.pop()
        key = id(current)
        children = _children(current)
        if done:
            on_path.discard(key)
            size = 1 + sum(sizes[id(child)] for child in children)
            if size > limit:
                raise _LimitExceeded(f"its aliases expand it to more than {limit:,} nodes")
            sizes[key] = size
            continue
        if key in sizes:
            continue
        if key in on_path:
            raise _LimitExceeded("a recursive alias (a node that contains itself)")
        on_path.add(key)
        stack.append((current, True))
        for child in children:
            if id(child) in on_path:
                raise _LimitExceeded("a recursive alias (a node that contains itself)")
            if id(child) not in sizes:
                stack.append((child, False))
    return sizes[id(node)]


def _distinct_nodes(node: yaml.Node) -> int:
    """How many distinct nodes the graph under ``node`` has (each shared node once)."""
    seen = {id(node)}
    stack = [node]
    while stack:
        for child in _children(stack.pop()):
            if id(child) not in seen:
                seen.add(id(child))
                stack.append(child)
    return len(seen)


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [part for pair in node.value for part in pair]
    return []


def load_yaml(
    text: str,
    what: str = "the YAML document",
    max_bytes: int = MAX_YAML_BYTES,
    max_aliases: int = MAX_YAML_ALIASES,
    max_depth: int = MAX_YAML_DEPTH,
    max_alias_nodes: int = MAX_YAML_ALIAS_NODES,
) -> Any:
    """Plain data (dicts, lists, strings, numbers, booleans, None) from YAML or JSON text.

    :raises ValueError: the text is too large, too deep, uses too many aliases, or is not YAML
    """
    if not isinstance(text, str):
        raise ValueError(f"{what} must be text, got {type(text).__name__}")
    size = len(text.encode("utf-8", errors="surrogatepass"))
    if size > max_bytes:
        raise ValueError(f"{what} is {size:,} bytes; the limit is {max_bytes:,} (is it the right file?)")
    loader = _LimitedSafeLoader(text, max_aliases, max_depth)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        expanded_size(node, _distinct_nodes(node) + max_alias_nodes)
        return loader.construct_document(node)
    except _LimitExceeded as error:
        raise ValueError(f"{what} is refused: {error}; write the values out instead") from None
    except yaml.YAMLError as error:
        first = str(error).strip().splitlines()
        raise ValueError(f"{what} is not valid YAML/JSON: {' '.join(first[:3])}") from None
    except RecursionError:  # pragma: no cover - the depth limit comes first
        raise ValueError(f"{what} is refused: nested too deeply") from None
    finally:
        loader.dispose()


def read_yaml_file(path: str | Path, what: str | None = None, max_bytes: int = MAX_YAML_BYTES) -> Any:
    """:func:`load_yaml` of a file, of which at most ``max_bytes + 1`` bytes are ever read.

    :raises FileNotFoundError: there is no such file
    :raises ValueError: it is not a regular file, too large, not UTF-8, or refused by load_yaml
    """
    file = Path(path)
    what = what or str(file)
    try:  # non-blocking, so that a FIFO is refused rather than waited on
        fd = os.open(file, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} does not exist") from None
    except OSError as error:
        raise ValueError(f"{what} cannot be read ({error.strerror}); check its permissions") from None
    with os.fdopen(fd, "rb") as stream:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = "a folder" if stat.S_ISDIR(mode) else "a FIFO, device or socket"
            raise ValueError(f"{what} is not a regular file ({kind}); give the path of a YAML file")
        try:
            raw = stream.read(max_bytes + 1)
        except OSError as error:
            raise ValueError(f"{what} cannot be read ({error.strerror})") from None
    if len(raw) > max_bytes:
        raise ValueError(f"{what} is larger than {max_bytes:,} bytes (is it the right file?)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{what} is not text (UTF-8)") from None
    return load_yaml(text, what=what, max_bytes=max_bytes)


__all__ = [
    "MAX_YAML_ALIASES",
    "MAX_YAML_BYTES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_ALIAS_NODES",
    "expanded_size",
    "load_yaml",
    "read_yaml_file",
]
