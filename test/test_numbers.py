"""The one parser of gain and vector input (controllers/numbers.py), in each of its uses."""

import array
from dataclasses import replace
import math

import numpy as np
import pytest

from planar_arm_sim.controllers import conditions, laws
from planar_arm_sim.controllers.numbers import parse_matrix, parse_numbers, parse_vector
from planar_arm_sim.errors import ConfigError, GainError
from planar_arm_sim.core import controller, params
from planar_arm_sim.tools import arguments, simulate, sweep


def test_every_user_of_four_numbers_calls_the_one_parser():
    # the validator, the law, the CLI's options, simulate, sweep: the same functions, not copies
    for module in (conditions, laws, arguments, sweep):
        assert module.parse_matrix is parse_matrix, module.__name__
    for module in (conditions, laws, arguments, simulate, sweep):
        assert module.parse_vector is parse_vector, module.__name__


@pytest.mark.parametrize('value', ['-20,5,5,-10', ' [-20, 5, 5, -10] ', [-20, 5, 5, -10],
                                   [[-20, 5], [5, -10]], np.array([[-20.0, 5], [5, -10]]),
                                   array.array('d', [-20, 5, 5, -10]), ('-20', ' 5', 5.0, -10)])
def test_each_way_of_writing_a_matrix_gives_the_same_one(value):
    out = parse_matrix(value, 'kp')
    assert out.dtype == float and out.tolist() == [[-20.0, 5.0], [5.0, -10.0]]


@pytest.mark.parametrize('value, message', [
    ('1,2,3', "--qd-deg must have exactly 2 numbers; got 3: ['1', '2', '3']"),
    ('[1, 2', '--qd-deg: not a JSON list of 2 numbers'),
    ('1, x', "--qd-deg[1] is not a number: 'x'"),
    ([1.0, math.inf], '--qd-deg[1] must be finite; got inf'),
    ([True, 1.0], '--qd-deg[0] is not a number: True'),
    (None, '--qd-deg must be 2 numbers; got None'),
])
def test_a_vector_is_refused_naming_the_input_the_value_and_the_rule(value, message):
    with pytest.raises(GainError) as err:
        parse_vector(value, '--qd-deg')
    assert str(err.value).startswith(message)


@pytest.mark.parametrize('value, message', [
    ('1,2', "q_desired must be an array of 2 doubles; got '1,2'"),  # a parameter is typed
    ([1.0, 2.0, 3.0], 'q_desired must have 2 elements; got 3: [1.0, 2.0, 3.0]'),
    ([1.0, '2'], "q_desired[1] must be a double; got '2'"),
    ([1.0, False], 'q_desired[1] must be a double; got False'),
    ([math.nan, 1.0], 'q_desired[0] must be finite; got nan'),
])
def test_a_parameter_array_is_refused_in_the_nodes_words(value, message):
    with pytest.raises(ConfigError) as err:
        parse_numbers(value, 'q_desired', 2, doubles=True, error=ConfigError)
    assert str(err.value) == message
    if not isinstance(value, str):  # a typed array: the nodes' table check says the same
        spec = replace(controller.CONTROLLER_TABLE['q_desired'], bounds=None)
        assert params._array_refusal(spec, list(value)) == message


def test_a_parameter_array_comes_back_as_floats():
    out = parse_numbers(array.array('d', [0.5, -1.0]), 'initial_positions', 2, doubles=True,
                        error=ConfigError)
    assert out.tolist() == [0.5, -1.0] and out.dtype == float
    assert parse_numbers([1, 2], 'effort_limit', 2, doubles=True).tolist() == [1.0, 2.0]
