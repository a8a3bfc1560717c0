"""Every input limit and default of the package, each written once.

The nodes' parameter tables (``core/plant.py``, ``core/controller.py``, ``core/params.py``), the
commands (``tools/arguments.py``, ``simulate``, ``validate``, ``reproduce``, ``sweep``), the
launch file and ``planar_arm demo`` read them here, so the command line refuses what the nodes
refuse, with the same bounds. ``test/test_limits.py`` checks that no other module of the product
spells one of these numbers. Ranges are closed intervals ``(low, high)``, as rcl's
``floating_point_range``. Nothing of the package is imported here (the bottom layer).
"""

# --- the integration step -----------------------------------------------------------------------

# s: the plant's RK4 step and every offline run's (the paper's figures resolve at 1 ms).
DEFAULT_DT = 1e-3
# s: the steps the plant node accepts (parameter dt), and so every command.
DT_RANGE = (1e-5, 0.1)
# The most steps (duration / dt) one offline run may take: simulate, the batch, reproduce,
# validate's run and the demo's monitor check it before anything is allocated. simulate keeps
# every sample (about 100 bytes a step: 1 GB here, an hour of sim time at dt = 0.36 ms); beyond
# it a run is a slip of dt (1e-12 s) that would die allocating or never end.
MAX_STEPS = 10_000_000

# s of sim time: the longest offline run a command takes (simulate --duration, validate
# --sim-duration, sweep --duration); their default is the paper's time axis (arm/paper.py).
MAX_DURATION = 3600.0

# --- joint angles ------------------------------------------------------------------------------

# rad, |theta_i| (set-points, initial positions): 16 turns keeps every torque and link sum
# finite; a set-point further out is a typo, not a pose. The commands take degrees: the same
# limit, converted.
MAX_ANGLE = 100.0

# --- the controller ----------------------------------------------------------------------------

# |entry| of Kp and Kv: beyond this the validator's eigenvalues overflow to nan and the law's
# torques to inf; no real gain for this arm comes near it (Table 1 torques are tens of N m).
MAX_GAIN = 1.0e6
# rad/s: the |q'| bound of k_c, eq. (94), and its range.
DEFAULT_VELOCITY_BOUND = 1.0
VELOCITY_BOUND_RANGE = (1.0e-6, 1.0e3)

# --- the plant ---------------------------------------------------------------------------------

# N m per joint: below the range the arm is effectively unactuated; above it, no motor. The
# default saturates no torque of the paper's cases.
DEFAULT_EFFORT_LIMIT = 1000.0
EFFORT_LIMIT_RANGE = (1e-3, 1e6)

# --- the model ---------------------------------------------------------------------------------

# The largest model parameter the nodes, model_ranges and the --model files accept: beyond it
# the dynamics' products overflow long before any real arm; a value that large is a typo.
MAX_MODEL_VALUE = 1.0e6
# A model parameter that must be > 0 is at least this (rcl ranges are closed intervals).
MIN_POSITIVE = 1e-9
# The largest condition number of a URDF arm's coordinate map T (q = T theta, arm/urdf_model.py):
# beyond it T^-1 loses most of the digits the dynamics carry; a map that bad is a mistake.
MAX_COORDINATE_CONDITION = 1e12

# --- the certified bound of k_g (controllers/gravity_bound.py) ---------------------------------

# The branch and bound stops once upper / lower - 1 is at most this (5 %)...
DEFAULT_GAP_TARGET = 0.05
# ...or after this many evaluations of dG/dq: a budget in work, never in wall-clock time, so the
# result is the same on a loaded machine. 2-3 link arms need a few thousand.
DEFAULT_BOUND_EVALUATIONS = 200_000
# The budget of ``conditions_n.arm_bounds`` (k_g and k_c of a URDF arm, each): a validation of
# the 6-dof example arm stays within a few seconds of CPU (docs/gravity_bound.md has the gaps).
ARM_BOUND_EVALUATIONS = 10_000
# k_c's amplitudes from the exact trigonometric form take 5**n evaluations of the Christoffel
# symbols: up to this many (n = 6); beyond it the geometric amplitudes (certified, looser).
MAX_TRIGONOMETRIC_SAMPLES = 5 ** 6

# --- the default case --------------------------------------------------------------------------

# The paper case the launch file, ``planar_arm demo`` and ``make demo`` run, and whose gains
# are the controller's parameter defaults (config/paper/fig4.yaml).
DEFAULT_PRESET = 'fig4'
