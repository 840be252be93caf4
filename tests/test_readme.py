"""The README and the manual (docs/*.md) are documentation users copy from and click through: the
control table in docs/protocol.md must match the firmware's, every relative link must reach a
file that exists (and a heading, when it names one), and the CLI page must name every command
there is and no command there is not."""

import re
from pathlib import Path

from host.cli import COMMANDS
from host.control_table import ITEMS

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
PROTOCOL = ROOT / "docs" / "protocol.md"
CLI = ROOT / "docs" / "cli.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]

# Pages other work is writing now, linked from the README's table and the docs index before they
# exist: a link to one of these is not checked while the file is missing, and is checked like any
# other once it is there. Delete an entry when its page lands.
PENDING_PAGES = frozenset(
    ROOT / "docs" / name
    for name in ()
)

ROW = re.compile(
    r"^\| (\d+) \| (\d+) \| `(\w+)` \| (\w+) \| (\w+) \| ([^|]+) \| (-?\d+) … (-?\d+) \|"
)
# [text](target) outside code: the target up to the first space or closing parenthesis
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
CODE_SPAN = re.compile(r"`[^`\n]*`")
HEADING = re.compile(r"^#{1,6} +(.+?) *#*$", re.M)
COMMAND = re.compile(r"\bhilbridge ([a-z][a-z-]*)")


def _rows() -> dict[str, tuple]:
    rows = {}
    for line in PROTOCOL.read_text().splitlines():
        m = ROW.match(line)
        if m:
            addr, size, name, area, access, default, lo, hi = m.groups()
            rows[name] = (int(addr), int(size), area, access, default.strip(), int(lo), int(hi))
    return rows


def test_docs_control_table_matches_the_firmware_definition():
    rows = _rows()
    assert sorted(rows) == sorted(item.name for item in ITEMS)
    for item in ITEMS:
        addr, size, area, access, default, lo, hi = rows[item.name]
        assert (addr, size, area, access, lo, hi) == (
            item.address, item.size, item.area, item.access, item.min, item.max), item.name
        if item.name != "id":  # the ID default depends on the axis: "1 + axis index"
            assert int(default) == item.default, item.name


def _prose(text: str) -> str:
    """The text without fenced blocks and code spans, where brackets are code, not links."""
    return CODE_SPAN.sub("", FENCE.sub("", text))


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]|\[([^\]]*)\]\([^)]*\)", r"\1", heading).strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _links(page: Path) -> list[str]:
    return LINK.findall(_prose(page.read_text()))


def _rel(path: Path) -> str:
    try:
        return str(path.relative_to(ROOT))
    except ValueError:  # a file outside the repository (the test's own pages)
        return str(path)


def _broken(page: Path) -> list[str]:
    broken = []
    for target in _links(page):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # https:, mailto: ...
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            if dest not in PENDING_PAGES:
                broken.append(f"{target}: no such file")
            continue
        if anchor and dest.suffix == ".md":
            anchors = {_slug(h) for h in HEADING.findall(FENCE.sub("", dest.read_text()))}
            if anchor not in anchors:
                broken.append(f"{target}: no heading #{anchor} in {_rel(dest)}")
    return broken


def test_every_relative_link_points_to_a_file_that_exists():
    broken = {p.relative_to(ROOT).as_posix(): b for p in PAGES if (b := _broken(p))}
    assert not broken, broken


def test_the_link_check_finds_a_broken_link_and_anchor(tmp_path):
    page = tmp_path / "page.md"
    (tmp_path / "there.md").write_text("# A heading (`x`)\n")
    page.write_text(
        "[ok](there.md) [ok](there.md#a-heading-x) [web](https://example.org) [self](#top)\n"
        "# Top\n`[not a link](nowhere.md)`\n```\n[nor this](nowhere.md)\n```\n"
        "[gone](missing.md) [bad anchor](there.md#nope)\n"
    )
    assert _broken(page) == ["missing.md: no such file",
                             "there.md#nope: no heading #nope in " + _rel(tmp_path / "there.md")]


def test_the_cli_page_names_every_command_and_the_front_page_only_real_ones():
    on_cli_page = set(COMMAND.findall(CLI.read_text()))
    missing = sorted(set(COMMANDS) - on_cli_page)
    assert not missing, f"docs/cli.md does not describe: {missing}"
    for page in (README, CLI):
        unknown = sorted(set(COMMAND.findall(page.read_text())) - set(COMMANDS))
        assert not unknown, f"{page.name} names commands that do not exist: {unknown}"
