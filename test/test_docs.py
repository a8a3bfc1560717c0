"""Every citation of the contract points into docs/contract.md, which ships in the repository.

Code, tests and README cite its sections as "contract §n" (or "docs/contract.md §n"); a citation
of a section the page does not have, or of a file users never see, is a dead link.
"""

import re
import subprocess
from pathlib import Path

import pytest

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


@pytest.mark.process
def test_every_contract_citation_names_a_section_of_the_page():
    sections = set(HEADING.findall(CONTRACT.read_text()))
    assert sections == {str(n) for n in range(1, len(sections) + 1)}, sections
    citations = [(str(path.relative_to(REPO)), number) for path in _tracked_text_files()
                 for number in CITATION.findall(path.read_text())]
    assert len(citations) > 30  # the code does cite it: an empty scan would prove nothing
    assert not _dead(citations, sections), _dead(citations, sections)
    # the same check catches a citation of a section that is not there
    assert _dead([('x.py', str(len(sections) + 1))], sections)


@pytest.mark.process
def test_no_citation_of_a_file_outside_the_repository():
    # SPEC.md was the project's internal contract; users have docs/contract.md instead.
    stale = [str(path.relative_to(REPO)) for path in _tracked_text_files()
             if re.search(r'\bSPEC\b', path.read_text()) and path.name != 'test_docs.py']
    assert not stale, stale


# --- the README and docs/ pages: links, paths, commands ----------------------------------------

PAGES = [REPO / 'README.md', *sorted((REPO / 'docs').glob('*.md'))]
LINK = re.compile(r'\]\(([^)\s]+)\)')
# A path in backquotes: a top-level folder of the repository, or a module folder of the package.
PATH = re.compile(r'`((?:planar_arm_sim|controllers|config|test|docs|launch|urdf|rviz|scripts|'
                  r'resource|core|ros|tools|arm|closed_loop)/[\w./-]*)`')
PACKAGE_FOLDERS = ('core/', 'ros/', 'tools/', 'arm/', 'closed_loop/')


def dead_links(page: Path, text: str) -> list[str]:
    """Return the relative links of a page whose file is not in the repository."""
    dead = []
    for target in LINK.findall(text):
        if re.match(r'[a-z]+:', target) or target.startswith('#'):
            continue
        if not (page.parent / target.split('#')[0]).exists():
            dead.append(f'{page.name}: link {target}')
    return dead


def missing_paths(page: Path, text: str) -> list[str]:
    """Return the repository paths a page names in backquotes that do not exist."""
    missing = []
    for name in PATH.findall(text):
        if 'N.' in name or '<' in name:  # a pattern (figN.yaml), not a file
            continue
        base = REPO / 'planar_arm_sim' if name.startswith(PACKAGE_FOLDERS) else REPO
        if not (base / name).exists():
            missing.append(f'{page.name}: path {name}')
    return missing


def test_every_link_and_path_of_the_readme_and_docs_exists():
    bad = [b for page in PAGES for b in dead_links(page, page.read_text(encoding='utf-8'))
           + missing_paths(page, page.read_text(encoding='utf-8'))]
    assert not bad, bad
    assert len(PAGES) >= 8
    page = REPO / 'docs' / 'x.md'  # the checks see what is not there
    assert dead_links(page, '[a](nodes.md) [b](gone.md) [c](https://x.org)') == [
        'x.md: link gone.md']
    assert missing_paths(page, '`core/plant.py` `core/gone.py` `config/paper/figN.yaml`') == [
        'x.md: path core/gone.py']


def commands_of(text: str) -> list[list[str]]:
    """Return every command line of a page's ```sh blocks, split as the shell would."""
    import shlex
    lines = []
    for block in re.findall(r'```sh\n(.*?)```', text, re.S):
        pending = ''
        for line in block.replace('\\\n', ' ').splitlines():
            pending += line + '\n'
            try:
                words = shlex.split(pending, comments=True)
            except ValueError:  # a quoted argument over several lines
                continue
            pending = ''
            if words:
                lines.append(words)
        assert not pending, f'unclosed quote in {pending!r}'
    return lines


def command_problems(text: str) -> list[str]:
    """Check each command a page names: make targets, executables, CLI verbs and options."""
    from planar_arm_sim.tools.cli import build_parser, COMMANDS
    makefile = (REPO / 'Makefile').read_text(encoding='utf-8')
    targets = set(re.findall(r'^([\w-]+):', makefile, re.M))
    executables = {p.name for p in (REPO / 'scripts').iterdir()}
    bad = [f'make {t}: no such target' for t in re.findall(r'`make ([\w-]+)', text)
           if t not in targets]
    bad += [f'planar_arm {c}: no such command'
            for c in re.findall(r'`planar_arm ([a-z]+)', text) if c not in COMMANDS]
    launch = (REPO / 'launch' / 'arm.launch.py').read_text(encoding='utf-8')
    arguments = set(re.findall(r"DeclareLaunchArgument\(\s*'(\w+)'", launch))
    parser = build_parser()
    for words in commands_of(text):
        if words[0] == 'make':
            bad += [f'make {t}: no such target' for t in words[1:]
                    if '=' not in t and t not in targets]
        elif words[:2] == ['ros2', 'run'] and words[2] == 'planar_arm_sim':
            if words[3] not in executables:
                bad.append(f'ros2 run planar_arm_sim {words[3]}: no such executable')
        elif words[:3] == ['ros2', 'launch', 'planar_arm_sim']:
            bad += [f'launch argument {w}: not declared' for w in words[4:]
                    if ':=' in w and w.split(':=')[0] not in arguments]
        elif words[0] == 'planar_arm' and '…' not in ' '.join(words):
            try:
                parser.parse_args(words[1:])
            except SystemExit:
                bad.append(f'{" ".join(words)}: planar_arm refuses these arguments')
    return bad


def test_every_command_the_readme_and_docs_name_exists(capsys):
    bad = [f'{page.name}: {b}' for page in PAGES
           for b in command_problems(page.read_text(encoding='utf-8'))]
    assert not bad, bad
    assert command_problems('`make nothing` `planar_arm fly`\n```sh\nplanar_arm validate --kq=1\n'
                            'ros2 run planar_arm_sim nope\n'
                            'ros2 launch planar_arm_sim arm.launch.py colour:=red\n```\n') == [
        'make nothing: no such target', 'planar_arm fly: no such command',
        'planar_arm validate --kq=1: planar_arm refuses these arguments',
        'ros2 run planar_arm_sim nope: no such executable',
        'launch argument colour:=red: not declared']
