"""The documentation stays navigable and honest: a short README that reaches every page under
docs/, links that point at files and headings that exist, one page per package, every page
opening with what it is for, and no hand-maintained figure that goes stale unnoticed (test counts,
suite timings: the test runner prints its own)."""

from pathlib import Path
import re

from conftest import ROOT

README = ROOT / 'README.md'
DOCS = ROOT / 'docs'
FENCE = re.compile(r'^(```|~~~).*?^\1[^\n]*$', re.M | re.S)
CODE_SPAN = re.compile(r'`[^`\n]+`')
LINK = re.compile(r'!?\[[^\]\n]*\]\(([^)\s]+)(?:\s+"[^"]*")?\)')
TEST_COUNT = re.compile(r'\b\d[\d,]*\s+(?:tests|passed|failed|skipped|deselected)\b', re.I)
DURATION = re.compile(r'\b\d+(?:[.,]\d+)?\s*(?:[–-]\s*\d+\s*)?'
                      r'(?:s|sec|seconds?|min|minutes?|h|hours?)\b')
SUITE = re.compile(r'test suite|suite takes|default run|\./ttcx test\b|run_tests\.py', re.I)
TOP_FOLDERS = ('scripts/', 'tests/', 'graphs/', 'docker/', 'requirements/', 'ros_ws/', 'docs/')


def pages():
    """:return: the README and every Markdown page under docs/."""
    return [README] + sorted(DOCS.rglob('*.md'))


def prose(path: Path) -> str:
    """:return: the page's text without fenced code blocks (links there are examples)."""
    return FENCE.sub('', path.read_text(encoding='utf-8'))


def links(path: Path):
    """:return: every relative link target of the page (code spans and fences left out)."""
    text = CODE_SPAN.sub('', prose(path))
    return [t for t in LINK.findall(text) if not re.match(r'^[a-z][a-z0-9+.-]*:', t)]


def slug(heading: str) -> str:
    """:return: GitHub's anchor for a heading."""
    text = re.sub(r'`|\*\*|\*', '', heading.strip().lower())
    return re.sub(r'[^\w\- ]', '', text).replace(' ', '-')


def anchors(path: Path) -> set:
    return {slug(m.group(1)) for m in re.finditer(r'^#{1,6}\s+(.*)$', prose(path), re.M)}


def target_of(page: Path, link: str) -> Path:
    file_part = link.split('#', 1)[0]
    return page if not file_part else (page.parent / file_part).resolve()


def test_the_readme_stays_under_15_kb():
    assert README.stat().st_size <= 15 * 1024, README.stat().st_size


def test_every_relative_link_in_the_docs_points_at_a_file_that_exists():
    broken = [(p.relative_to(ROOT), t) for p in pages() for t in links(p)
              if not target_of(p, t).exists()]
    assert not broken, broken


def test_every_link_to_a_heading_names_a_heading_that_exists():
    broken = []
    for page in pages():
        for link in links(page):
            if '#' not in link:
                continue
            target, anchor = target_of(page, link), link.split('#', 1)[1]
            if target.suffix == '.md' and target.exists() and anchor not in anchors(target):
                broken.append((page.relative_to(ROOT), link))
    assert not broken, broken


def test_every_docs_page_is_reachable_from_the_readme():
    seen, todo = set(), [README.resolve()]
    while todo:
        page = todo.pop()
        if page in seen:
            continue
        seen.add(page)
        for link in links(page):
            target = target_of(page, link)
            if target.suffix == '.md' and target.exists():
                todo.append(target)
    orphans = [p.relative_to(ROOT) for p in DOCS.rglob('*.md') if p.resolve() not in seen]
    assert not orphans, orphans


def test_the_readme_links_every_docs_page_in_its_table_of_contents():
    linked = {target_of(README, t) for t in links(README)}
    missing = [p.relative_to(ROOT) for p in DOCS.rglob('*.md')
               if not p.name.startswith('_') and p.resolve() not in linked]
    assert not missing, missing


def test_every_package_has_a_page():
    packages = [d.name for d in (ROOT / 'ros_ws/src').iterdir() if (d / 'package.xml').exists()]
    missing = [p for p in packages if not (DOCS / 'packages' / f'{p}.md').exists()]
    assert packages and not missing, missing


def test_every_docs_page_starts_with_a_sentence_saying_what_it_is_for():
    bad = []
    for page in sorted(DOCS.rglob('*.md')):
        blocks = [b.strip() for b in page.read_text(encoding='utf-8').split('\n\n') if b.strip()]
        title_ok = bool(blocks) and re.match(r'^# \S', blocks[0]) and '\n' not in blocks[0]
        opening = blocks[1] if len(blocks) > 1 else ''
        opening_ok = (re.match(r'^[A-Z`*_\w]', opening) and not opening.startswith(('#', '|'))
                      and '.' in opening)
        if not (title_ok and opening_ok):
            bad.append(page.relative_to(ROOT))
    assert not bad, bad


def test_no_page_states_a_test_count():
    found = [(p.relative_to(ROOT), m.group(0)) for p in pages()
             for m in TEST_COUNT.finditer(p.read_text(encoding='utf-8'))]
    assert not found, found


def test_no_page_states_how_long_the_test_suite_takes():
    found = []
    for page in pages():
        for sentence in re.split(r'(?<=[.;:])\s+|\n\n', prose(page)):
            if SUITE.search(sentence) and DURATION.search(sentence):
                found.append((page.relative_to(ROOT), sentence.strip()[:120]))
    assert not found, found


def test_repository_paths_in_code_spans_exist_once_their_package_does():
    """A path written as code (`scripts/fault_drill.py`) must exist; paths into a package that
    another branch creates are checked once that package's folder is there."""
    missing = []
    for page in pages():
        for span in CODE_SPAN.findall(prose(page)):
            path = span.strip('`').rstrip('/')
            if not re.fullmatch(r'[\w.\-/]+', path) or not path.startswith(TOP_FOLDERS):
                continue
            parts = path.split('/')
            if parts[0] == 'ros_ws' and len(parts) >= 3 and parts[1] == 'src':
                if not (ROOT / 'ros_ws/src' / parts[2]).exists():
                    continue
            if not (ROOT / path).exists():
                missing.append((page.relative_to(ROOT), path))
    assert not missing, missing


def test_the_test_helpers_see_a_failing_link_and_an_orphan(tmp_path):
    """The checks above find what they are for (guards against a regex that matches nothing)."""
    page = tmp_path / 'p.md'
    page.write_text('# P\n\nSee [a](missing.md), [b](#there), `[c](code.md)` and '
                    '[web](https://example.org).\n\n## There\n\n```\n[d](fenced.md)\n```\n')
    assert links(page) == ['missing.md', '#there']
    assert not target_of(page, 'missing.md').exists()
    assert 'there' in anchors(page)
    assert TEST_COUNT.search('the suite ran 211 tests') and TEST_COUNT.search('1,234 passed')
    assert not TEST_COUNT.search('20 seeds, 1,440 steps')
