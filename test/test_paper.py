"""planar_arm_sim.arm.paper, the paper's facts, against the params files the nodes read.

config/paper/figN.yaml stays the source of each case's law and gains; paper.py holds the
set-point, the start, the law of each figure and the numbers reproduce compares with. Neither may
contradict the other, and each fact's two spellings (deg and rad, link and joint) agree exactly.
"""

import math

import numpy as np
import pytest
import yaml

from planar_arm_sim.arm import paper
from planar_arm_sim.arm.model import joint_to_link, link_to_joint
from planar_arm_sim.core.presets import load_case, preset_path, PRESETS
from planar_arm_sim.controllers.laws import LAW_NAMES


def test_the_presets_are_the_papers_figures():
    assert PRESETS is paper.PRESETS
    assert list(paper.CASES) == list(PRESETS) == [f'fig{n}' for n in range(2, 9)]
    assert all(preset_path(name).is_file() for name in PRESETS)


@pytest.mark.parametrize('name', paper.PRESETS)
def test_each_params_file_runs_the_papers_law_from_q0_to_q_d(name):
    case = load_case(name)
    assert case.law == paper.CASES[name].law
    # Exactly the floats paper.py holds (the yaml spells them out to 17 digits).
    assert case.q_desired_joint == paper.QD_JOINT
    assert case.initial_positions == paper.Q0_JOINT
    assert case.initial_velocities == (0.0, 0.0)
    # Only the refused case runs with enforcement off, on purpose.
    assert case.enforce_conditions == paper.CASES[name].accepted


@pytest.mark.parametrize('name', paper.PRESETS)
def test_each_params_files_comments_say_what_paper_py_says(name):
    text = preset_path(name).read_text()
    header = text.splitlines()[0]
    c = paper.CASES[name]
    assert header.startswith(f'# Fig. {name[3:]}: ') and c.kp_eq in header, header
    assert ('Converges' in header) == c.converges, header
    q0, qd = (', '.join(f'{v:g}' for v in p) for p in (paper.Q0_LINK_DEG, paper.QD_LINK_DEG))
    assert f'q0 = [{q0}] deg, q_d = [{qd}] deg (link angles)' in text
    if not c.converges:
        assert f'q_inf ~ [{paper.Q_INF_FIG5[0]}, {paper.Q_INF_FIG5[1]}] deg' in text


def test_the_set_point_spellings_agree_exactly():
    assert tuple(np.radians(paper.QD_LINK_DEG)) == paper.QD_LINK
    assert tuple(np.radians(paper.QD_JOINT_DEG)) == paper.QD_JOINT
    assert tuple(np.radians(paper.Q0_JOINT_DEG)) == paper.Q0_JOINT
    assert joint_to_link(paper.QD_JOINT).tolist() == list(paper.QD_LINK)
    assert link_to_joint(paper.QD_LINK).tolist() == list(paper.QD_JOINT)
    assert paper.QD_LINK_DEG == (90.0, -45.0) and paper.Q0_LINK_DEG == (0.0, 0.0)


def test_each_law_has_a_title_and_its_first_case():
    assert set(paper.LAW_TITLES) == set(LAW_NAMES) == set(paper.LAW_PRESETS)
    for law, name in paper.LAW_PRESETS.items():
        first = next(n for n in PRESETS if paper.CASES[n].law == law)
        assert name == first and load_case(name).law == law


def test_the_controller_nodes_default_set_point_is_the_papers():
    # The node's defaults are Fig. 4's params file; its q_desired default is paper.QD_JOINT.
    from planar_arm_sim.core.controller import CONTROLLER_TABLE
    default = CONTROLLER_TABLE['q_desired'].default
    assert default == list(paper.QD_JOINT)
    doc = yaml.safe_load(preset_path('fig4').read_text())
    assert doc['/**/planar_arm_controller']['ros__parameters']['q_desired'] == default


def test_the_expected_numbers_refer_to_cases_that_exist():
    cases = ([c for c, *_ in paper.SETTLE] + [c for c, *_ in paper.EIGENVALUES]
             + [c for c, *_ in paper.KV_BOUNDS] + list(paper.PEAKS))
    assert set(cases) <= set(PRESETS)
    for _, _, values, _ in paper.EIGENVALUES:
        assert values[0] <= values[1] < 0  # ascending, negative definite (paper sign)
    assert math.isclose(paper.FIG5_PAPER_T, 5.0)
    assert not paper.CASES['fig5'].converges and len(paper.Q_INF_FIG5) == 2
