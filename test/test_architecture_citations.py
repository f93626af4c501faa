"""The code cites the architecture that is in the repository, by sections that exist."""

from pathlib import Path
import re

WORKSPACE = Path(__file__).resolve().parents[1]
ARCHITECTURE = WORKSPACE / 'docs' / 'architecture.md'
#: ``docs/architecture.md``, "Section"  or  ``docs/architecture.md`` ("Section")
CITATION = re.compile(r'docs/architecture\.md``(?:,\s*|\s*\()"([^"]+)"')


def sources() -> list[Path]:
    """Return the workspace's code and documents, this file excepted."""
    files = [WORKSPACE / 'README.md']
    for folder in ('src', 'test', 'bench', 'tools', 'docs'):
        files += [p for p in (WORKSPACE / folder).rglob('*')
                  if p.suffix in ('.py', '.md', '.sh', '.yaml') and p.is_file()]
    this = Path(__file__).resolve()
    return [p for p in files if p.resolve() != this]


def test_nothing_cites_a_design_document_that_is_not_in_the_repository():
    citing = [str(p.relative_to(WORKSPACE)) for p in sources()
              if 'design.md' in p.read_text(errors='replace')]
    assert citing == []


def test_every_cited_section_of_the_architecture_exists():
    headings = {line.lstrip('#').strip() for line in ARCHITECTURE.read_text().splitlines()
                if line.startswith('#')}
    cited = {(str(p.relative_to(WORKSPACE)), section) for p in sources()
             for section in CITATION.findall(p.read_text(errors='replace'))}
    assert len(cited) >= 5, cited  # the stamps, the wire format, the experiment topics ...
    assert {(path, section) for path, section in cited if section not in headings} == set()
