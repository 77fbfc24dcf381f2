"""The parameter tables of docs/ros.md (sim, collect) and docs/ros_nodes.md (language,
policy) against what each node declares: the same names, the same defaults, the same
ranges where a table gives one as ``lo..hi``, and the writable parameters (and only those)
named as settable while the node runs. The nodes are built in this process with their real
declarations, so a declaration changed in the code without its row fails here."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from rosfleet_util import fresh_namespace, local_language, ros_context

DOCS = Path(__file__).resolve().parents[1] / "docs"
SECTIONS = {  # node -> (page, heading of its section)
    "sim": ("ros.md", "## The simulator node"),
    "collect": ("ros.md", "## The collect action"),
    "language": ("ros_nodes.md", "## language_node"),
    "policy": ("ros_nodes.md", "## policy_node"),
}


@pytest.fixture(scope="module", autouse=True)
def _ros():
    yield from ros_context()


def _declared(node) -> dict:
    """name -> (default, descriptor) of a built node."""
    return {
        name: (node.params.defaults[name], descriptor)
        for name, (_, descriptor) in node.params._declared.items()
    }


def _built(name: str) -> dict:
    ns = fresh_namespace("params")
    if name == "language":
        language = local_language(ns)
        try:
            return _declared(language.node)
        finally:
            language.stop()
    if name == "collect":
        from findshape_ros.collect_node import _parameters

        return _parameters()
    from findshape_ros.policy_node import PolicyNode
    from findshape_ros.sim_node import SimNode

    node = (SimNode if name == "sim" else PolicyNode)(namespace=ns)
    try:
        return _declared(node)
    finally:
        close = getattr(node, "close", None)
        if callable(close):
            close()
        node.destroy_node()


def _section(node: str) -> str:
    page, heading = SECTIONS[node]
    text = (DOCS / page).read_text()
    body = text.split(heading + "\n", 1)[1]
    return re.split(r"^## ", body, maxsplit=1, flags=re.M)[0]


def _rows(section: str) -> tuple[list[str], dict[str, list[str]]]:
    """The first table whose header starts with 'parameter': its header cells and, per
    parameter name, that row's cells (a row naming several parameters gives each its part
    of a comma-separated default)."""
    lines = section.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| parameter |"))
    header = [c.strip() for c in lines[start].strip("|").split("|")]
    rows: dict[str, list[str]] = {}
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        names = re.findall(r"`(\w+)`", cells[0])
        defaults = [d.strip() for d in cells[1].split(",")] if len(names) > 1 else [cells[1]]
        for i, name in enumerate(names):
            rows[name] = [cells[0], defaults[min(i, len(defaults) - 1)], *cells[2:]]
    return header, rows


def _default_matches(text: str, value) -> bool:
    text = text.strip()
    number = re.search(r"\(([-\d.]+)\)$", text)  # "`MAX_INSTRUCTION_CHARS` (500)"
    if number:
        text = number[1]
    text = text.strip("`")
    if isinstance(value, bool):
        return text == str(value).lower()
    if isinstance(value, (int, float)):
        try:
            return float(text) == float(value)
        except ValueError:
            return False
    return (text in ("''", '""') and value == "") or text == value


def _range(descriptor) -> tuple[float, float] | None:
    r = descriptor.floating_point_range or descriptor.integer_range
    return (r[0].from_value, r[0].to_value) if r else None


def _settable(section: str) -> tuple[set[str], bool]:
    """The names the section says can be set while the node runs, and whether it says so as
    'all but ...' (then the names are the read-only ones)."""
    prose = " ".join(line for line in section.splitlines() if not line.startswith("|"))
    for sentence in re.split(r"(?<=[.;])\s+", prose):
        if (
            "while" in sentence
            and re.search(r"\bruns?\b|running", sentence)
            and re.search(r"can be (set|changed)", sentence)
        ):
            all_but = "All but" in sentence
            if all_but:
                sentence = sentence.split("All but", 1)[1]
            return set(re.findall(r"`(\w+)`", sentence.split("can be")[0])), all_but
    return set(), False


@pytest.mark.parametrize("node", list(SECTIONS))
def test_docs_parameter_tables_are_the_nodes_declarations(node):
    declared = _built(node)
    section = _section(node)
    header, rows = _rows(section)
    assert set(rows) == set(declared), (node, sorted(set(rows) ^ set(declared)))
    ranged = "range" in header
    for name, (default, descriptor) in declared.items():
        cells = rows[name]
        assert _default_matches(cells[1], default), (node, name, cells[1], default)
        if ranged:
            m = re.match(r"^(-?[\d.]+)\.\.(-?[\d.]+)(?:,|$)", cells[2])
            if m and _range(descriptor) is not None:
                assert (float(m[1]), float(m[2])) == tuple(map(float, _range(descriptor))), (
                    node,
                    name,
                    cells[2],
                )
    writable = {n for n, (_, d) in declared.items() if not d.read_only}
    named, all_but = _settable(section)
    said = set(declared) - named if all_but else named
    assert said == writable, (node, "settable while running", sorted(said), sorted(writable))
