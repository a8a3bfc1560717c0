"""README.md's facts against the code: the generated interface tables, the two set-up commands.

The interface tables (parameters, topics with QoS, services, exit codes, the CLI) are generated
by ``make interfaces`` from the parameter tables, from what a real plant and controller create,
and from errors.py; here they are regenerated in memory and compared with the committed README,
so a node that switches a profile, a table entry changed, or a row edited by hand fails.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import re

import pytest

from planar_arm_sim.ros.controller_node import ControllerNode
from planar_arm_sim.ros.plant_node import PlantNode
from planar_arm_sim.tools import demo as demo_command, interface_tables

REPO = Path(__file__).resolve().parent.parent
README = REPO / 'README.md'
MAKEFILE = REPO / 'Makefile'


@pytest.fixture
def generated(ros):
    """Return the README's generated sections, from a plant and a controller of this code."""
    plant, controller = ros.add(PlantNode), ros.add(ControllerNode)
    return interface_tables.sections(*interface_tables.nodes_facts(plant, controller))


def test_the_committed_interface_tables_are_current(generated):
    pages = {README, *interface_tables.ELSEWHERE.values()}
    assert len(pages) > 1
    for page in pages:
        diff = interface_tables.stale(page.read_text(encoding='utf-8'),
                                      interface_tables.for_page(generated, page))
        assert not diff, (f'{page.name} is not what `{interface_tables.COMMAND}` writes; run '
                          f'it:\n{diff}')


def test_the_currency_check_fails_on_an_edited_or_missing_table(generated):
    text = README.read_text(encoding='utf-8')
    row = next(line for line in text.splitlines() if line.startswith('| `dt` |'))
    generated = interface_tables.for_page(generated)
    diff = interface_tables.stale(text.replace(row, row.replace('0.001', '0.002')), generated)
    assert f'\n-{row.replace("0.001", "0.002")}\n' in diff and f'\n+{row}\n' in diff, diff
    topics = text.replace('keep-last 5000', 'keep-last 100', 1)
    assert 'keep-last 100' in interface_tables.stale(topics, generated)
    marker = interface_tables.BEGIN.format('services')
    with pytest.raises(KeyError, match='services'):
        interface_tables.rewrite(text.replace(marker, ''), generated)


def test_every_table_entry_and_node_endpoint_is_in_the_tables(generated):
    from planar_arm_sim.core.controller import CONTROLLER_PARAMETERS
    from planar_arm_sim.core.plant import PLANT_PARAMETERS
    for key, table in (('plant', PLANT_PARAMETERS), ('controller', CONTROLLER_PARAMETERS)):
        text = '\n'.join(generated[f'{key}-parameters'])
        for spec in table:
            name = spec.name if not spec.name.startswith('model.') else 'model.m1'
            assert f'`{name}`' in text, (key, spec.name)
    topics = '\n'.join(generated['topics'])
    for topic in ('`joint_states`', '`effort_controller/commands`', '`/clock`', '`end_effector`',
                  '`/diagnostics`', '`~/acknowledged`', 'keep-last 1 |', 'keep-last 10000'):
        assert topic in topics, topic
    services = '\n'.join(generated['services'])
    for service in ('~/reset', '~/pause', '~/unpause', '~/validate_gains'):
        assert f'`{service}`' in services, service
    assert '| 2 | `EXIT_BAD_INPUT` |' in '\n'.join(generated['exit-codes'])


# --- the two set-up commands -------------------------------------------------------------------

def setup_commands(text: str) -> list[str]:
    """Return the command lines of the README's 'Two commands on a fresh machine' block."""
    section = text.split('\n## Two commands on a fresh machine\n', 1)[1].split('\n## ', 1)[0]
    block = section.split('```sh\n', 1)[1].split('```', 1)[0]
    return [line.partition('#')[0].strip() for line in block.splitlines() if line.strip()]


def recipe(makefile: str, target: str) -> str:
    """Return a Makefile target's recipe, its continuation lines joined."""
    m = re.search(rf'^{re.escape(target)}:[^\n]*\n((?:\t[^\n]*\n)+)', makefile, re.M)
    assert m, f'no target {target} in the Makefile'
    return ' '.join(m[1].replace('\\\n', ' ').split())


def variable(makefile: str, name: str) -> str:
    return re.search(rf'^{name} [?:]?=[ \t]*(.*)$', makefile, re.M)[1].strip()


def test_the_readme_names_exactly_the_two_setup_commands():
    assert setup_commands(README.read_text(encoding='utf-8')) == ['make demo', 'make test']
    assert setup_commands('\n## Two commands on a fresh machine\n\n```sh\nmake demo\n```\n') == \
        ['make demo']  # the check sees a command left out


def test_make_demo_runs_the_nodes_on_the_papers_defaults():
    makefile = MAKEFILE.read_text(encoding='utf-8')
    demo = recipe(makefile, 'demo')
    assert '$(BIN)/planar_arm demo --preset $(PRESET) --duration $(DURATION)' in demo, demo
    assert '--composed' not in demo.replace('$(if $(COMPOSED),--composed)', '')  # two processes
    parser = argparse.ArgumentParser()
    demo_command.add_arguments(parser)
    defaults = parser.parse_args([])
    assert variable(makefile, 'PRESET') == defaults.preset
    assert float(variable(makefile, 'DURATION')) == defaults.duration


def test_make_test_runs_every_test():
    makefile = MAKEFILE.read_text(encoding='utf-8')
    test = recipe(makefile, 'test').replace('$(PYTEST)', variable(makefile, 'PYTEST'))
    assert '-m pytest' in test and '$(PYTEST_ARGS)' in test, test
    assert variable(makefile, 'PYTEST_ARGS') == ''  # nothing deselected by default
    assert not re.search(r'\s(-m|-k|--deselect)\s', test.replace('-m pytest', '')), test


def test_the_readme_reads_in_five_minutes():
    lines = README.read_text(encoding='utf-8').splitlines()
    assert len(lines) <= 200, f'README.md has {len(lines)} lines; move rationale to docs/'
