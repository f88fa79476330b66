#!/usr/bin/env python3
"""Checks that every citation of the project's algorithms reference resolves.

Usage: scripts/check_citations.py [REPO_ROOT]   (default: the folder above this script)

Scans the repository's tracked text files (`git ls-files`, read-only) for mentions of the file
name of docs/algorithms.md. A citation is the name (bare, or as the path docs/algorithms.md, or a
relative path that leads to it from the citing file) followed by a section list, possibly on the
next comment line:

    §4   §4.2   §8-9   §3-§4   §5, §8-9   §4 last paragraph, §5   §5 "Exactness test"   §4, "Units"

Every section number N must be a heading `## N.` in docs/algorithms.md (N.M: a heading `N.M` at
any level below), and a quoted paragraph name right after a section must appear in that section
(case and spacing ignored). The list ends at a closing bracket, a semicolon, a sentence end, the
word "paper" (what follows belongs to the paper) or the next mention.

Also reported: a path that does not lead to docs/algorithms.md (e.g. ../shared/docs/algorithms.md,
an absolute path or a URL), and a bare file name without a section (write the path
docs/algorithms.md when the file itself is meant; a Markdown link whose target is the file is fine).

Output: one line `path:line: reason` per unresolved citation and exit status 1, or
`N citations resolve` and exit status 0. Binary files, docs/algorithms.md itself and this script
are not scanned. Standard library only.
"""
import bisect
import os
import re
import subprocess
import sys

DOC = "docs/algorithms.md"
NAME = "algorithms" + ".md"  # spelled apart so that this file never cites anything itself
SELF = "scripts/check_citations.py"

# Characters that can be part of a path token written before the file name.
PATH_CHARS = re.compile(r"[\w.~/\\:%+@-]")
MENTION = re.compile(re.escape(NAME) + r"(?![\w-])")
# Between the mention and the first §: an optional closing ` or ** or ', comma or colon, blanks,
# and at most one line break followed by a comment leader.
LEAD = re.compile(r"(?:`|\*\*|')?[,:]?[ \t]*(?:\r?\n[ \t]*(?://+|#+|\*+|--|;+|%+)?[ \t]*)?(?=§)")
NUM = r"\d+(?:\.\d+)?"
ITEM = re.compile(r"§[ \t]*(" + NUM + r")(?:[ \t]*[-–][ \t]*§?[ \t]*(" + NUM + r"))?")
# A quoted name right after an item: optional comma and blanks, then "..." or “...”.
QUOTED = re.compile(r"[ \t]*,?[ \t]*(?:\"([^\"\n]{1,120})\"|“([^”\n]{1,120})”)")
# Where a citation's section list ends.
STOP = re.compile(r"[)\]};(]|\.(?=\s|$)|\n[ \t]*\n|\bpaper\b|" + re.escape(NAME))


def heading_sections(doc_text):
    """{section key: text} for `## N.` sections, plus sub-headings numbered N.M."""
    sections, subsections = {}, set()
    current, lines = None, []
    for line in doc_text.splitlines():
        m = re.match(r"##[ \t]+(\d+)\.(?:[ \t]|$)", line)
        if m:
            if current is not None:
                sections[current] = "\n".join(lines)
            current, lines = m.group(1), [line]
            continue
        if re.match(r"##[ \t]", line) and current is not None:  # an unnumbered level-2 heading
            sections[current] = "\n".join(lines)
            current, lines = None, []
            continue
        m = re.match(r"#{2,6}[ \t]+(\d+\.\d+)(?:[.\s]|$)", line)
        if m:
            subsections.add(m.group(1))
        if current is not None:
            lines.append(line)
    if current is not None:
        sections[current] = "\n".join(lines)
    return sections, subsections


def normalise(s):
    return " ".join(s.replace("*", " ").replace("_", " ").split()).casefold()


def line_of(pos, starts):
    """1-based line number of text offset pos, given the sorted offsets of line starts."""
    return bisect.bisect_right(starts, pos)


def path_token(text, pos):
    """The path written in front of the file name that starts at pos ('' for the bare name)."""
    start = pos
    while start > 0 and PATH_CHARS.match(text[start - 1]):
        start -= 1
    prefix = text[start:pos]
    while prefix.startswith(":"):  # "see:name" is a label, not a path
        prefix = prefix[1:]
    return prefix


def markdown_link_target(text, end):
    """If the mention ending at `end` is the text of a Markdown link [..](target), the target."""
    m = re.match(r"`?\]\(([^)\s]+)\)", text[end:end + 300])
    return m.group(1) if m else None


def leads_to_doc(root, rel_file, prefix):
    """Whether prefix + NAME, written in rel_file, denotes root/docs/algorithms.md."""
    if "://" in prefix or prefix.startswith(("/", "\\", "~")):
        return False
    target = os.path.normpath(os.path.join(root, DOC))
    written = (prefix + NAME).replace("\\", "/")
    candidates = [os.path.join(root, os.path.dirname(rel_file), written)]
    if prefix in ("docs/", "./docs/"):
        candidates.append(os.path.join(root, written))  # root-relative: the project's convention
    return any(os.path.normpath(c) == target for c in candidates)


def check_item(key, sections, subsections):
    if "." in key:
        major = key.split(".")[0]
        if major not in sections:
            return f"§{key}: no '## {major}.' heading in {DOC}"
        if key not in subsections:
            return f"§{key}: no heading numbered {key} in §{major} of {DOC}"
        return None
    if key not in sections:
        return f"§{key}: no '## {key}.' heading in {DOC}"
    return None


def expand(a, b):
    """Section keys of an item: §a or the range §a-b."""
    if b is None:
        return [a]
    if "." in a or "." in b:
        return [a, b]
    lo, hi = int(a), int(b)
    if hi < lo:
        return None
    return [str(k) for k in range(lo, hi + 1)]


def scan_file(root, rel, text, sections, subsections, problems):
    """Appends the unresolved citations of one file to `problems`; returns how many resolve."""
    starts = [0] + [m.end() for m in re.finditer(r"\n", text)]
    count = 0
    for m in MENTION.finditer(text):
        pos, end = m.start(), m.end()
        line = line_of(pos, starts)
        prefix = path_token(text, pos)
        if prefix and prefix[-1] not in "/\\":
            continue  # part of another name (e.g. my_algorithms.md)
        if prefix and not leads_to_doc(root, rel, prefix):
            problems.append((rel, line, f"'{prefix}{NAME}' does not lead to {DOC} (cite {DOC} §N)"))
            continue
        lead = LEAD.match(text, end)
        if not lead:
            if prefix:
                continue  # the path docs/algorithms.md itself: a mention of the file
            target = (markdown_link_target(text, end) or "").split("#")[0]
            if target.endswith(NAME):
                continue  # [name](target): a link to the file; its target is checked as a mention
            if os.path.dirname(rel) == os.path.dirname(DOC):
                continue  # beside it in docs/, the bare name is the relative path to the file
            problems.append((rel, line, f"bare '{NAME}' without a section (cite {DOC} §N, or write the path {DOC})"))
            continue
        p = lead.end()
        while True:
            it = ITEM.match(text, p)
            if not it:
                break
            a, b = it.group(1), it.group(2)
            iline = line_of(it.start(), starts)
            shown = f"§{a}" + (f"-{b}" if b else "")
            keys = expand(a, b)
            p = it.end()
            q = QUOTED.match(text, p)
            name = None
            if q:
                name = q.group(1) or q.group(2)
                p = q.end()
            if keys is None:
                bad = [f"{shown}: empty range"]
            else:
                bad = [r for r in (check_item(k, sections, subsections) for k in keys) if r]
            if name is not None and not bad:
                for k in keys:
                    body = sections.get(k.split(".")[0], "")
                    if normalise(name) not in normalise(body):
                        bad.append(f"{shown} \"{name}\": no paragraph named \"{name}\" in §{k} of {DOC}")
            problems.extend((rel, iline, r) for r in bad)
            if not bad:
                count += 1
            # The next item of the same list: a later § before the list ends.
            nxt = text.find("§", p, p + 200)
            stop = STOP.search(text, p)
            if nxt < 0 or (stop and stop.start() < nxt):
                break
            p = nxt
    return count


def tracked_files(root):
    out = subprocess.run(["git", "-C", root, "ls-files", "-z"], check=True, capture_output=True).stdout
    return [f for f in out.decode("utf-8", "surrogateescape").split("\0") if f]


def main(argv):
    root = os.path.abspath(argv[1] if len(argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    try:
        files = tracked_files(root)
    except (OSError, subprocess.CalledProcessError) as e:
        print(f"{root}: not a git checkout ({e})", file=sys.stderr)
        return 2
    problems = []
    doc_path = os.path.join(root, DOC)
    try:
        with open(doc_path, encoding="utf-8") as f:
            sections, subsections = heading_sections(f.read())
    except OSError:
        problems.append((DOC, 1, "missing: no citation can resolve"))
        sections, subsections = {}, set()
    total = 0
    for rel in sorted(files):
        if rel in (DOC, SELF):
            continue
        path = os.path.join(root, rel)
        if not os.path.isfile(path) or os.path.islink(path):
            continue
        try:
            with open(path, "rb") as f:
                data = f.read()
        except OSError:
            continue
        if b"\0" in data[:8192]:
            continue  # binary
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            continue  # not text
        if NAME not in text:
            continue
        total += scan_file(root, rel, text, sections, subsections, problems)
    for rel, line, reason in problems:
        print(f"{rel}:{line}: {reason}")
    if problems:
        return 1
    print(f"{total} citations resolve")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
