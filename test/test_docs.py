"""
The documentation's cross-references resolve, and code cites only what a reader can open.

- Every relative link of README.md and docs/*.md points to an existing file and, when it has
  an anchor, to a heading of that file (GitHub's slugs: lower case, punctuation dropped,
  spaces as hyphens, repeated headings numbered -1, -2, ...).
- Code, tests, benchmarks and case files cite no issue numbers and no numbered items
  (readers of the repository cannot open them), every docs/*.md file they name exists, and
  every anchor of a docs file they cite (the path, then "#" and the anchor) is a heading of
  that file: the pitfalls of section 7 of the method's document are cited so.
"""

import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCUMENTS = sorted([ROOT / 'README.md', *(ROOT / 'docs').glob('*.md')])
SOURCE_FOLDERS = ('lowthrust_core', 'lowthrust_ros', 'test', 'bench', 'config')
SOURCE_SUFFIXES = ('.py', '.yaml', '.yml', '.md', '.txt', '.xml', '.cfg')

FENCE = re.compile(r'^(```|~~~)')
HEADING = re.compile(r'^(#{1,6})\s+(.*?)\s*#*\s*$')
INLINE_CODE = re.compile(r'`[^`]*`')
HTML_COMMENT = re.compile(r'<!--.*?-->', re.DOTALL)
LINK = re.compile(r'(?<!!)\[[^\]]*\]\(([^)\s]+)(?:\s+"[^"]*")?\)')
ISSUE_CITATION = re.compile(r'\bissues?\s+#?\d', re.IGNORECASE)
DOCS_PATH = re.compile(r'\bdocs/[\w.-]+\.md\b')
DOCS_ANCHOR = re.compile(r'\b(docs/[\w.-]+\.md)#([\w-]+)')
NUMBERED_CITATION = re.compile(r'\bpitfall\s+\d', re.IGNORECASE)


def prose_lines(text):
    """Yield the lines of a markdown text outside fenced code blocks and HTML comments."""
    text = HTML_COMMENT.sub('', text)
    fenced = False
    for line in text.splitlines():
        if FENCE.match(line.lstrip()):
            fenced = not fenced
            continue
        if not fenced and not line.startswith('    '):
            yield line


def slug(heading):
    """Return GitHub's anchor of a heading's text (before numbering repeats)."""
    text = INLINE_CODE.sub(lambda match: match.group(0)[1:-1], heading)
    text = re.sub(r'\[([^\]]*)\]\([^)]*\)', r'\1', text)  # a link keeps its text
    text = re.sub(r'[^\w\- ]', '', text.lower())
    return text.replace(' ', '-')


def anchors(path):
    """Return the set of heading anchors of a markdown file, repeats numbered."""
    seen = {}
    found = set()
    for line in prose_lines(path.read_text(encoding='utf-8')):
        match = HEADING.match(line)
        if not match:
            continue
        base = slug(match.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        found.add(base if count == 0 else f'{base}-{count}')
    return found


def relative_links(path):
    """Return the relative link targets of a markdown file (code spans left out)."""
    targets = []
    for line in prose_lines(path.read_text(encoding='utf-8')):
        for target in LINK.findall(INLINE_CODE.sub('', line)):
            if not re.match(r'^[a-z][a-z0-9+.-]*:', target):  # not http:, mailto:, ...
                targets.append(target)
    return targets


def source_files():
    """Yield the text files of the code, test, benchmark and configuration folders."""
    for folder in SOURCE_FOLDERS:
        for path in sorted((ROOT / folder).rglob('*')):
            if path.is_file() and path.suffix in SOURCE_SUFFIXES \
                    and '__pycache__' not in path.parts:
                yield path


def test_slugs_follow_github():
    assert slug('Transfer specification (YAML)') == 'transfer-specification-yaml'
    assert slug('Settings (`solver:` in the specification)') == \
        'settings-solver-in-the-specification'
    assert slug('5. Continuation (`continuation`, `solver`)') == \
        '5-continuation-continuation-solver'
    assert slug('profile.csv') == 'profilecsv'


@pytest.mark.parametrize('document', DOCUMENTS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(document):
    broken = []
    for target in relative_links(document):
        file_part, _, anchor = target.partition('#')
        linked = (document.parent / file_part).resolve() if file_part else document
        if not linked.exists():
            broken.append(f'{target}: no file {linked.relative_to(ROOT)}')
        elif anchor and linked.suffix == '.md' and anchor not in anchors(linked):
            broken.append(f'{target}: no heading #{anchor} in {linked.relative_to(ROOT)}')
    assert not broken, f'{document.name}: ' + '; '.join(broken)


def test_every_document_is_reachable_from_the_readme():
    """Follow the relative links from README.md: every docs/*.md file is reached."""
    reached, todo = set(), [ROOT / 'README.md']
    while todo:
        document = todo.pop()
        if document in reached or not document.exists():
            continue
        reached.add(document)
        for target in relative_links(document):
            file_part = target.partition('#')[0]
            if file_part.endswith('.md'):
                todo.append((document.parent / file_part).resolve())
    unreached = sorted(p.relative_to(ROOT).as_posix() for p in set(DOCUMENTS) - reached)
    assert not unreached, f'not linked from README.md or the documents it links: {unreached}'


def test_no_issue_numbers_in_code():
    cited = [f'{path.relative_to(ROOT)}:{number}: {line.strip()}'
             for path in source_files()
             for number, line in enumerate(path.read_text(encoding='utf-8').splitlines(), 1)
             if ISSUE_CITATION.search(line)]
    assert not cited, 'cite a docs/ section or a test instead:\n' + '\n'.join(cited)


def test_docs_cited_in_code_exist():
    missing = sorted({f'{path.relative_to(ROOT)}: {name}'
                      for path in source_files()
                      for name in DOCS_PATH.findall(path.read_text(encoding='utf-8'))
                      if not (ROOT / name).exists()})
    assert not missing, missing


def test_anchors_cited_in_code_are_headings():
    cited = {(path.relative_to(ROOT).as_posix(), name, anchor)
             for path in source_files()
             for name, anchor in DOCS_ANCHOR.findall(path.read_text(encoding='utf-8'))}
    assert any(name == 'docs/method.md' for _, name, _ in cited), 'no pitfall is cited'
    unknown = sorted(item for item in cited
                     if not (ROOT / item[1]).exists() or item[2] not in anchors(ROOT / item[1]))
    assert not unknown, unknown


def test_no_numbered_pitfalls_in_code():
    cited = [f'{path.relative_to(ROOT)}:{number}: {line.strip()}'
             for path in [*source_files(), *DOCUMENTS]
             for number, line in enumerate(path.read_text(encoding='utf-8').splitlines(), 1)
             if NUMBERED_CITATION.search(line)]
    assert not cited, 'cite the pitfall by its anchor instead:\n' + '\n'.join(cited)
