"""The paper's facts in one place: its set-point, its seven cases and every number it prints.

The paper runs each case from q0 = [0, 0] deg to q_d = [90, -45] deg in link (absolute)
angles, eq. (102), which on the wire (joint angles, contract §2) is [90, -135] deg. Each case's
law and gains are in its params file, config/paper/figN.yaml (the nodes read them; this module
does not repeat the gains); ``test/test_paper.py`` checks that those files and this module agree.

The expected numbers below are what ``planar_arm reproduce`` compares with: each comes with the
place in the paper that prints it and, for values read off a plot, the paper's own words.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

# --- the set-point and the start, eq. (102) ----------------------------------------------------

Q0_LINK_DEG = (0.0, 0.0)
Q0_JOINT_DEG = (0.0, 0.0)
QD_LINK_DEG = (90.0, -45.0)
QD_JOINT_DEG = (90.0, -135.0)  # theta2 = q2 - q1
# The same in rad (exactly np.radians of the degrees).
Q0_JOINT = (0.0, 0.0)
QD_LINK = (math.pi / 2, -math.pi / 4)
QD_JOINT = (math.pi / 2, -3 * math.pi / 4)

# --- the cases ---------------------------------------------------------------------------------

PRESETS = ('fig2', 'fig3', 'fig4', 'fig5', 'fig6', 'fig7', 'fig8')
DURATION = 20.0  # s: the time axis of Figs. 2-8

# The four laws: their names in the paper and the equation that defines each.
LAW_TITLES = {
    'pd_gravity': ('PD plus gravity compensation', '(11)'),
    'pd_desired_gravity': ('PD plus desired gravity compensation', '(22)'),
    'computed_torque': ('computed torque', '(55)-(56)'),
    'augmented_pd': ('augmented PD plus gravity compensation', '(71)'),
}
# The paper's (first) case for each law (contract §4): the base gains when none are given.
LAW_PRESETS = {'pd_gravity': 'fig2', 'pd_desired_gravity': 'fig4', 'computed_torque': 'fig6',
               'augmented_pd': 'fig7'}


@dataclass(frozen=True)
class PaperCase:
    """What the paper prints about one figure: its law, the gains' equations, the verdict."""

    law: str
    kp_eq: str
    kv_eq: str
    accepted: bool
    converges: bool


CASES = {
    'fig2': PaperCase('pd_gravity', '(104a)', '(104b)', True, True),
    'fig3': PaperCase('pd_gravity', '(105a)', '(105b)', True, True),
    'fig4': PaperCase('pd_desired_gravity', '(107a)', '(107b)', True, True),
    'fig5': PaperCase('pd_desired_gravity', '(108)', '(107b)', False, False),
    'fig6': PaperCase('computed_torque', '(109a)', '(109b)', True, True),
    'fig7': PaperCase('augmented_pd', '(113a)', '(113b)', True, True),
    'fig8': PaperCase('augmented_pd', '(114a)', '(114b)', True, True),
}

# --- the numbers the paper prints --------------------------------------------------------------

K_G, K_C = 12.2625, 0.5  # (106), (110)
U_INF = 1.7342  # the steady command of every converging case: Fig. N(c) text, Discussion
Q_INF_FIG5 = (27.2468, -42.1061)  # text after Fig. 5, link deg
# The paper's q_inf of Fig. 5 is the continuous loop's state at t = 5.0 s to all four decimals
# (not the equilibrium, which the arm is still creeping towards); the paper gives no run length.
FIG5_PAPER_T = 5.0
# (quantity key, metrics field, index, paper value, the paper's words)
PEAKS = {
    'fig2': [('dq1_max', 'dq_max_link_deg_s', 0, 150.0, 'about 150 deg/s'),
             ('dq2_min', 'dq_min_link_deg_s', 1, -50.0, '≈ −50 deg/s'),
             ('u1_max', 'u_max', 0, 45.0, 'about 45'),
             ('u2_min', 'u_min', 1, -15.0, '−15')],
    'fig3': [('dq1_max', 'dq_max_link_deg_s', 0, 60.0, 'around 60 deg/s'),
             ('dq2_min', 'dq_min_link_deg_s', 1, -80.0, '≈ −80 deg/s'),
             ('u1_max', 'u_max', 0, 16.0, 'around 16'),
             ('u2_max', 'u_max', 1, 3.0, '3')],
}
# (case, paper value in s, the paper's words, where)
SETTLE = [
    ('fig2', 7.0, 'about 7 s', 'Sec. PD + gravity, Figs. 2-3'),
    ('fig3', 7.0, 'about 7 s', 'Sec. PD + gravity, Figs. 2-3'),
    ('fig2', 10.0, 'almost 10 s', 'Discussion (law 11)'),
    ('fig4', 4.0, 'almost 4 s', 'Discussion (law 22)'),
    ('fig6', 5.0, 'about 5 s', 'Discussion (law 55-56)'),
    ('fig7', 6.0, 'almost 6 s', 'Discussion (law 71)'),
]
# (case, matrix, paper's eigenvalues ascending, equation)
EIGENVALUES = [
    ('fig3', 'kp', (-3.0, -1.0), 'text after (105)'),
    ('fig3', 'kv', (-3.0, -1.0), 'text after (105)'),
    ('fig4', 'kp', (-20.1926, -14.8074), 'text after (107)'),
    ('fig5', 'kp', (-20.0990, -9.9010), 'text after (108)'),
    ('fig7', 'kp', (-22.0711, -7.9289), '(111a), (111b)'),
    ('fig7', 'kv', (-22.0711, -7.9289), 'text after (113)'),
    ('fig8', 'kp', (-3.6180, -1.3820), 'text after (114)'),
    ('fig8', 'kv', (-3.6180, -1.3820), 'text after (114)'),
]
# (case, the bound b of (100b) on Kv, equation)
KV_BOUNDS = [('fig7', -1.3918, '(112)'), ('fig8', -1.3090, '(115)')]
