"""Every relative link of the repository's Markdown leads somewhere.

For each Markdown file git tracks, every inline link and image ``[text](target)`` and
every reference definition ``[label]: target`` outside fenced code blocks and inline code
spans must name a file or directory that exists (relative to the Markdown file's own
directory, or to the repository root when it starts with ``/``), and a ``#fragment`` on
a Markdown file (or on the file itself, ``(#x)``) must be the GitHub anchor of one of
that file's headings. Web and mail links (``http:``, ``https:``, ``mailto:``) are not
followed.

The module needs neither the wheel nor any fixture:
``python3 -m pytest --noconftest -q tests/python/test_markdown_links.py``.
"""

import pathlib
import re
import subprocess
import unicodedata
import urllib.parse

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]

#: Targets with these schemes are not checked.
EXTERNAL = ("http:", "https:", "mailto:")

MARKDOWN_SUFFIXES = (".md", ".markdown")

_FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")
_ATX = re.compile(r"^ {0,3}(#{1,6})(?:[ \t]+(.*?))?[ \t]*$")
_SETEXT = re.compile(r"^ {0,3}(=+|-+)[ \t]*$")
_REFERENCE = re.compile(r"^ {0,3}\[([^\]\n]+)\]:[ \t]*(<[^>\n]*>|\S+)")
_BLANK_LINE = re.compile(r"\n[ \t]*\n")
_HTML_ANCHOR = re.compile(r"<a\s[^>]*\b(?:name|id)\s*=\s*[\"']([^\"']+)[\"']", re.IGNORECASE)


# --------------------------------------------------------------------------------------
# Reading a Markdown file


def blank_fences(text):
    """The text with every fenced code block's lines (fences included) blanked with
    spaces, so that offsets and line numbers stay those of the file."""
    out = []
    fence = None  # (character, length) of the open fence
    for line in text.split("\n"):
        m = _FENCE.match(line)
        if fence is None:
            if m and not (m.group(1)[0] == "`" and "`" in line[m.end():]):
                fence = (m.group(1)[0], len(m.group(1)))
                out.append(" " * len(line))
            else:
                out.append(line)
        else:
            if m and m.group(1)[0] == fence[0] and len(m.group(1)) >= fence[1] \
                    and not line[m.end():].strip():
                fence = None
            out.append(" " * len(line))
    return "\n".join(out)


def blank_code_spans(text):
    """The text with every inline code span (backticks included) replaced by spaces,
    newlines kept. A code span opens with a run of N backticks and closes with the next
    run of exactly N within the same paragraph; an unmatched run is literal text."""
    chars = list(text)
    runs = []
    for m in re.finditer(r"`+", text):
        start = m.start() + (1 if _escaped(text, m.start()) else 0)  # "\`" is literal
        if start < m.end():
            runs.append((start, m.end()))
    i = 0
    while i < len(runs):
        start, end = runs[i]
        n = end - start
        closing = None
        for j in range(i + 1, len(runs)):
            if _BLANK_LINE.search(text, end, runs[j][0]):
                break  # a blank line ends the paragraph
            if runs[j][1] - runs[j][0] == n:
                closing = j
                break
        if closing is None:
            i += 1
            continue
        for k in range(start, runs[closing][1]):
            if chars[k] != "\n":
                chars[k] = " "
        i = closing + 1
    return "".join(chars)


def _escaped(text, i):
    """Whether the character at i is backslash-escaped."""
    backslashes = 0
    while i - 1 - backslashes >= 0 and text[i - 1 - backslashes] == "\\":
        backslashes += 1
    return backslashes % 2 == 1


def _destination(text, i):
    """Parse a link destination starting just after ``(`` at index i: returns
    (destination, index of the closing parenthesis) or None when it is not one."""
    n = len(text)
    while i < n and text[i] in " \t":
        i += 1
    if i < n and text[i] == "\n":
        i += 1
        while i < n and text[i] in " \t":
            i += 1
    if i < n and text[i] == "<":
        close = text.find(">", i + 1)
        if close < 0 or "\n" in text[i:close]:
            return None
        dest, i = text[i + 1:close], close + 1
    else:
        start, depth = i, 0
        while i < n and not text[i].isspace():
            if text[i] == "(" and not _escaped(text, i):
                depth += 1
            elif text[i] == ")" and not _escaped(text, i):
                if depth == 0:
                    break
                depth -= 1
            i += 1
        dest = text[start:i]
    # An optional title, then the closing parenthesis.
    while i < n and text[i] in " \t\n":
        i += 1
    if i < n and text[i] in "\"'(":
        closer = {"\"": "\"", "'": "'", "(": ")"}[text[i]]
        i += 1
        while i < n and not (text[i] == closer and not _escaped(text, i)):
            i += 1
        i += 1
        while i < n and text[i] in " \t\n":
            i += 1
    if i < n and text[i] == ")":
        return dest, i
    return None


def links(text):
    """Every link of a Markdown text: (line, source, target) for the inline links and
    images and for the reference definitions, outside fenced code and code spans."""
    plain = blank_code_spans(blank_fences(text))
    found = []

    for i, ch in enumerate(plain):
        if ch != "]" or i + 1 >= len(plain) or plain[i + 1] != "(" or _escaped(plain, i):
            continue
        # The matching opening bracket, within the same paragraph.
        depth, j = 0, i - 1
        while j >= 0:
            if plain[j] == "]" and not _escaped(plain, j):
                depth += 1
            elif plain[j] == "[" and not _escaped(plain, j):
                if depth == 0:
                    break
                depth -= 1
            elif _BLANK_LINE.match(plain, j):
                j = -1
                break
            j -= 1
        if j < 0:
            continue
        parsed = _destination(plain, i + 2)
        if parsed is None:
            continue
        dest, close = parsed
        start = j - 1 if j > 0 and plain[j - 1] == "!" else j
        source = " ".join(text[start:close + 1].split())
        found.append((plain.count("\n", 0, start) + 1, source, dest))

    for number, line in enumerate(plain.split("\n"), start=1):
        m = _REFERENCE.match(line)
        if m and not m.group(1).startswith("^"):
            dest = m.group(2)
            if dest.startswith("<") and dest.endswith(">"):
                dest = dest[1:-1]
            found.append((number, line.strip(), dest))

    found.sort(key=lambda link: link[0])
    return found


# --------------------------------------------------------------------------------------
# GitHub's heading anchors


def heading_text(markdown):
    """The text a heading renders to: code spans keep their content without the
    backticks, links and images their text, emphasis and HTML tags disappear, escapes
    give the escaped character."""
    parts = re.split(r"(`+)(.+?)\1", markdown)
    out = []
    # re.split with two groups gives [text, ticks, code, text, ticks, code, ...].
    for k in range(0, len(parts), 3):
        if k > 0:
            code = parts[k - 1]
            if len(code) > 2 and code[0] == code[-1] == " " and code.strip():
                code = code[1:-1]  # one space each side is padding, as CommonMark says
            out.append(code)
        prose = parts[k]
        prose = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", prose)
        prose = re.sub(r"!?\[([^\]]*)\]\[[^\]]*\]", r"\1", prose)
        prose = re.sub(r"<[^>]+>", "", prose)
        prose = re.sub(r"(\*{1,3}|~~)(.+?)\1", r"\2", prose)
        prose = re.sub(r"(?<![0-9A-Za-z])(_{1,3})(.+?)\1(?![0-9A-Za-z])", r"\2", prose)
        prose = re.sub(r"\\([!-/:-@\[-`{-~])", r"\1", prose)
        out.append(prose)
    return "".join(out)


def github_slug(heading):
    """GitHub's anchor of a heading's text (before de-duplication): the rendered text
    lowercased, every character removed but letters, marks, digits, connector
    punctuation (the underscore), spaces and hyphens, then each space made a hyphen."""
    text = heading_text(heading).strip().lower()
    kept = "".join(
        c for c in text
        if c in " -" or unicodedata.category(c)[0] in "LMN" or unicodedata.category(c) == "Pc"
    )
    return kept.replace(" ", "-")


def headings(text):
    """The heading texts of a Markdown text, in order, outside fenced code blocks."""
    lines = blank_fences(text).split("\n")
    found = []
    for k, line in enumerate(lines):
        m = _ATX.match(line)
        if m:
            title = m.group(2) or ""
            title = re.sub(r"(?:^|[ \t]+)#+$", "", title)  # an optional closing sequence
            found.append(title.strip())
            continue
        if k > 0 and _SETEXT.match(line):
            previous = lines[k - 1]
            if previous.strip() and not _ATX.match(previous) and not _SETEXT.match(previous) \
                    and not re.match(r"^ {0,3}([-*+>]|\d+[.)])[ \t]", previous) \
                    and not previous.lstrip().startswith("|"):
                found.append(previous.strip())
    return found


def anchors(text):
    """Every anchor of a Markdown text: the headings' GitHub slugs, a repeated slug
    suffixed -1, -2, ... as GitHub does, and the names of explicit HTML anchors."""
    seen = set()
    result = []
    for title in headings(text):
        base = github_slug(title)
        slug, count = base, 0
        while slug in seen:
            count += 1
            slug = f"{base}-{count}"
        seen.add(slug)
        result.append(slug)
    for m in _HTML_ANCHOR.finditer(blank_fences(text)):
        result.append(m.group(1))
    return result


# --------------------------------------------------------------------------------------
# The repository


def tracked_markdown():
    """The repository's Markdown files, as git lists them."""
    try:
        done = subprocess.run(["git", "ls-files", "-z", "--", "*.md"], cwd=REPO,
                              capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        pytest.skip(f"git is not usable here: {e}")
    if done.returncode != 0:
        pytest.skip(f"not a git checkout: {done.stderr.strip()}")
    return [REPO / name for name in done.stdout.split("\0") if name]


def problem(md_file, dest, anchor_cache):
    """Why a link's target does not resolve, or None when it does."""
    if dest.lower().startswith(EXTERNAL):
        return None
    if not dest.strip():
        return "empty link target"
    path_part, _, fragment = dest.partition("#")
    path_part = urllib.parse.unquote(path_part)
    fragment = urllib.parse.unquote(fragment)
    if not path_part:
        target = md_file
    elif path_part.startswith("/"):
        target = REPO / path_part.lstrip("/")
    else:
        target = md_file.parent / path_part
    resolved = target.resolve()
    if resolved != REPO and REPO not in resolved.parents:
        return "points outside the repository"
    if not resolved.exists():
        return f"no such file or directory: {resolved.relative_to(REPO)}"
    if not fragment or not resolved.is_file() or resolved.suffix.lower() not in MARKDOWN_SUFFIXES:
        return None
    if resolved not in anchor_cache:
        anchor_cache[resolved] = anchors(resolved.read_text(encoding="utf-8"))
    if fragment not in anchor_cache[resolved]:
        return f"no heading with the anchor #{fragment} in {resolved.relative_to(REPO)}"
    return None


def broken_links(files):
    """(file, line, link, reason) for every broken link of the given Markdown files."""
    cache = {}
    broken = []
    for md_file in files:
        text = md_file.read_text(encoding="utf-8")
        for line, source, dest in links(text):
            why = problem(md_file, dest, cache)
            if why:
                broken.append((md_file.relative_to(REPO), line, source, why))
    return broken


# --------------------------------------------------------------------------------------
# Tests


def test_github_slug_matches_hand_derived_anchors():
    # Punctuation goes, each space becomes a hyphen.
    assert github_slug("The log: never overwritten, rotated, written through") == \
        "the-log-never-overwritten-rotated-written-through"
    # The backticks go and their content stays; ":", "(", ".", ")" and "!" go.
    assert github_slug("`standstilld demo`: what it prints (v2.0)!") == \
        "standstilld-demo-what-it-prints-v20"
    # The underscore stays, "::" goes.
    assert github_slug("Batches over the cores (`standstill_control::batch`)") == \
        "batches-over-the-cores-standstill_controlbatch"
    # "&" goes, and both spaces around it become hyphens.
    assert github_slug("Arming & disarming") == "arming--disarming"
    # A link keeps its text, emphasis loses its markers.
    assert github_slug("[The contract](docs/contract.md), *briefly*") == "the-contract-briefly"
    # Repeated headings get -1, -2; a "#" line in a fence is no heading; setext counts.
    text = "# Tests\n\n```\n# not a heading\n```\n\n## Tests\n\nA title\n===\n\n## Tests\n"
    assert anchors(text) == ["tests", "tests-1", "a-title", "tests-2"]


def test_link_parser_skips_code_and_finds_wrapped_links():
    text = (
        "See [the\nloop](loop.md#timing), ![a figure](figures/a.svg \"title\") and\n"
        "`[not](a-link.md)`, ``[nor `this`](one.md)``.\n\n"
        "```sh\n[inside](a-fence.md)\n```\nAfter the fence, [one more](after.md).\n\n"
        "[label]: ref/target.md\n"
    )
    assert links(text) == [
        (1, "[the loop](loop.md#timing)", "loop.md#timing"),
        (2, '![a figure](figures/a.svg "title")', "figures/a.svg"),
        (8, "[one more](after.md)", "after.md"),
        (10, "[label]: ref/target.md", "ref/target.md"),
    ]


def test_every_relative_link_resolves():
    files = tracked_markdown()
    assert files, "git lists no Markdown file"
    broken = broken_links(files)
    assert not broken, f"{len(broken)} broken Markdown link(s):\n" + "\n".join(
        f"  {path}:{line}: {source}: {why}" for path, line, source, why in broken
    )
