"""Every citation of the contract points into docs/contract.md, which ships in the repository.

Code, tests and README cite its sections as "contract §n" (or "docs/contract.md §n"); a citation
of a section the page does not have, or of a file users never see, is a dead link.
"""

import re
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CONTRACT = REPO / 'docs' / 'contract.md'
CITATION = re.compile(r'contract(?:\.md)? §(\d+)')
HEADING = re.compile(r'^## §(\d+) ', re.M)


def _tracked_text_files():
    names = subprocess.run(['git', 'ls-files'], cwd=REPO, capture_output=True, text=True,
                           check=True).stdout.split()
    for name in names:
        path = REPO / name
        if path.suffix in ('.py', '.md', '.urdf', '.yaml', '.xml', '.cfg', '.rviz'):
            yield path


def _dead(citations, sections):
    return sorted(c for c in citations if c[1] not in sections)


def test_every_contract_citation_names_a_section_of_the_page():
    sections = set(HEADING.findall(CONTRACT.read_text()))
    assert sections == {str(n) for n in range(1, len(sections) + 1)}, sections
    citations = [(str(path.relative_to(REPO)), number) for path in _tracked_text_files()
                 for number in CITATION.findall(path.read_text())]
    assert len(citations) > 30  # the code does cite it: an empty scan would prove nothing
    assert not _dead(citations, sections), _dead(citations, sections)
    # the same check catches a citation of a section that is not there
    assert _dead([('x.py', str(len(sections) + 1))], sections)


def test_no_citation_of_a_file_outside_the_repository():
    # SPEC.md was the project's internal contract; users have docs/contract.md instead.
    stale = [str(path.relative_to(REPO)) for path in _tracked_text_files()
             if re.search(r'\bSPEC\b', path.read_text()) and path.name != 'test_docs.py']
    assert not stale, stale
