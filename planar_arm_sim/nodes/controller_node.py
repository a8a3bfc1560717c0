"""``ros2 run planar_arm_sim controller``: the paper's four laws (``planar_arm_controller``).

Subscribes ``joint_states`` (mapped by name), publishes ``effort_controller/commands`` once per
state (both node-relative). Every change of the law, the gains, the velocity bound or the model
goes through the gain validator first: with ``enforce_conditions`` (default) a change that breaks
the law's conditions is refused with the validator's reason and nothing changes.
``~/validate_gains`` (SetParametersAtomically) answers the same question without applying
anything.
"""

from __future__ import annotations

import math
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterType, SetParametersResult
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from planar_arm_sim.arm.paper import QD_JOINT
from planar_arm_sim.nodes.controller import (
    decide, Decision, descriptor_refusal, MAX_ANGLE, MAX_GAIN, read_joint_state,
    unchanged_read_only)
from planar_arm_sim.controllers.laws import LAW_NAMES
from planar_arm_sim.nodes.plant import stamp_label, state_digest
from planar_arm_sim.nodes.ros_common import (
    COMMAND_QOS, COMMANDS_TOPIC, current_values, declare_model_parameters, default_use_sim_time,
    describe, diagnostics, DIAGNOSTICS_TOPIC, DuplicateWatch, JOINT_STATES_TOPIC,
    NEWEST_STATE_QOS, plain, quiet_on_shutdown, run, StartupError, steady_clock)

NODE_NAME = 'planar_arm_controller'
WARN_PERIOD_S = 2.0
GRAPH_CHECK_S = 0.5  # a second controller or plant is reported within this
# The paper's Fig. 4 case (eq. 107) and set-point (eq. 102) in joint coordinates.
DEFAULT_LAW = 'pd_desired_gravity'
DEFAULT_KP = [-15.0, -1.0, -1.0, -20.0]
DEFAULT_KV = [-2.0, -1.0, -1.0, -6.0]
DEFAULT_Q_DESIRED = list(QD_JOINT)


def refusal_reason(params: Sequence[Parameter], decision: Decision) -> str:
    """decide()'s reason; a well-formed change the conditions refuse also says which it was."""
    if decision.successful or decision.config is None:
        return decision.reason  # ConfigError: names the parameter already
    values = [(p.name, p.value.tolist() if hasattr(p.value, 'tolist') else p.value)
              for p in params]
    changed = ', '.join(f'{name} = {value!r}' for name, value in values)
    return f'{changed} refused: {decision.reason}'


class ControllerNode(Node):

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.stats = {'states': 0, 'commands': 0, 'invalid_states': 0, 'nonfinite_commands': 0,
                      'refused_changes': 0}
        gain = (f'4 doubles [k11, k12, k21, k22], each within [-{MAX_GAIN:g}, {MAX_GAIN:g}]; '
                'symmetric, negative definite (the conditions of the law)')
        inherited = set(self._parameters)
        array = ParameterType.PARAMETER_DOUBLE_ARRAY
        self.declare_parameter('control_law', DEFAULT_LAW, describe(
            'the law: pd_gravity (eq. 11), pd_desired_gravity (eq. 22), computed_torque '
            '(eq. 55-56), augmented_pd (eq. 71)', constraints=' | '.join(LAW_NAMES)))
        self.declare_parameter('kp', DEFAULT_KP, describe(
            'Kp, 2x2 row-major, NEGATIVE definite (paper sign), acting on the absolute link '
            'angle error phi = q - q_d', type_=array, constraints=gain))
        self.declare_parameter('kv', DEFAULT_KV, describe(
            "Kv, 2x2 row-major, NEGATIVE definite (paper sign), acting on q'", type_=array,
            constraints=gain))
        self.declare_parameter('q_desired', DEFAULT_Q_DESIRED, describe(
            'set-point in joint coordinates [theta1, theta2], rad (paper: [pi/2, -3pi/4])',
            type_=array, constraints=f'2 doubles, each within [-{MAX_ANGLE:g}, {MAX_ANGLE:g}] '
                                     'rad'))
        self.declare_parameter('enforce_conditions', True, describe(
            "refuse law/gain/model changes that break the paper's conditions (eq. 21, 54, 64, "
            '100); false: apply them with a warning'))
        self.declare_parameter('velocity_bound', 1.0, describe(
            "|q'| bound used for k_c of eq. (94), rad/s", low=1e-6, high=1e3))
        self.declare_parameter('model_ranges', '', describe(
            "ranges of the arm's parameters the gains must pass for (a payload), NAME=LOW:HIGH "
            "separated by spaces or commas, e.g. 'm2=1:1.5 a2=0.25:0.3'; '' = the model is "
            'exact', constraints='NAME=LOW:HIGH ...'))
        self.declare_parameter('diagnostics_period', 1.0, describe(
            'period of /diagnostics, wall-clock s', read_only=True, low=0.01, high=3600.0))
        declare_model_parameters(self)
        self._param_names = [n for n in self._parameters if n not in inherited]
        default_use_sim_time(self, True)

        decision = decide(self._values())
        if not decision.successful:
            raise StartupError(f'{NODE_NAME}: refusing to start: {decision.reason}')
        self._apply(decision)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._cmd_pub = self.create_publisher(Float64MultiArray, COMMANDS_TOPIC, COMMAND_QOS)
        self._command = Float64MultiArray(
            layout=MultiArrayLayout(dim=[MultiArrayDimension(size=2, stride=2)]),
            data=[0.0, 0.0])
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._state_sub = self.create_subscription(JointState, JOINT_STATES_TOPIC,
                                                   self._on_state, NEWEST_STATE_QOS)
        self.create_service(SetParametersAtomically, '~/validate_gains', self._on_validate)
        self._duplicates = DuplicateWatch(self, {
            self._cmd_pub.topic_name: ('another controller publishes commands', 1, 0),
            self._state_sub.topic_name: ('several plants publish states', 0, 1)})
        self.create_timer(self.get_parameter('diagnostics_period').value,
                          self._publish_diagnostics, clock=steady_clock())
        self.create_timer(GRAPH_CHECK_S, self._check_graph, clock=steady_clock())
        cfg = decision.config
        self.get_logger().info(
            f'controller: law {cfg.law}, Kp {cfg.kp.ravel().tolist()}, Kv '
            f'{cfg.kv.ravel().tolist()}, q_desired {cfg.q_desired_joint.tolist()} rad (joint), '
            f'enforce_conditions {cfg.enforce}; {decision.result.reason}')

    # --- parameters ------------------------------------------------------------------------

    def _values(self, changes: Sequence[Parameter] = ()) -> dict:
        values = current_values(self, self._param_names)
        values.update({p.name: p.value for p in changes})
        return values

    def _apply(self, decision: Decision) -> None:
        self.decision = decision
        if decision.reason:
            self.get_logger().warning(decision.reason)

    def set_parameters(self, parameter_list: Sequence[Parameter]) -> list[SetParametersResult]:
        # One at a time, as rclpy does, but through the check below.
        return [self.set_parameters_atomically([p]) for p in parameter_list]

    def _without_no_ops(self, params: Sequence[Parameter]) -> list[Parameter]:
        """``params`` less read-only ones set to their value (a loaded dump): not a change."""
        same = unchanged_read_only(params, self.has_parameter, self.describe_parameter,
                                   lambda n: self.get_parameter(n).value)
        return [p for p in params if p not in same]

    def set_parameters_atomically(self, parameter_list: Sequence[Parameter]
                                  ) -> SetParametersResult:
        # The /set_parameters services land here too: refuse undeclared, type and read-only
        # errors with a reason naming the parameter and the value (rclpy's own names neither).
        changes = self._without_no_ops(parameter_list)
        reason = descriptor_refusal(changes, self.has_parameter, self.describe_parameter)
        if reason:
            result = SetParametersResult(successful=False, reason=reason)
        elif not changes:
            result = SetParametersResult(successful=True)
        else:
            result = super().set_parameters_atomically(changes)
        if not result.successful:
            self.stats['refused_changes'] += 1
        return result

    def _on_set_parameters(self, params: Sequence[Parameter]) -> SetParametersResult:
        # Validate only: no side effects here (the change may still be refused by another check).
        decision = decide(self._values(params))
        return SetParametersResult(successful=decision.successful,
                                   reason=refusal_reason(params, decision))

    def _on_parameters_set(self, params: Sequence[Parameter]) -> None:
        decision = decide(self._values())
        self._apply(decision)
        changed = ', '.join(f'{p.name}={plain(p.value)}' for p in params)
        self.get_logger().info(f'applied {changed}; {decision.result.reason}')

    def _on_validate(self, request: SetParametersAtomically.Request,
                     response: SetParametersAtomically.Response
                     ) -> SetParametersAtomically.Response:
        """Dry run: the answer a SetParametersAtomically with these parameters would get."""
        try:
            changes = [Parameter.from_parameter_msg(p) for p in request.parameters]
        except Exception as err:  # a malformed request message: say so, don't crash
            response.result = SetParametersResult(successful=False,
                                                  reason=f'malformed parameters: {err}')
            return response
        # exactly the checks set_parameters_atomically makes, in the same order
        changes = self._without_no_ops(changes)
        reason = descriptor_refusal(changes, self.has_parameter, self.describe_parameter)
        if reason:
            response.result = SetParametersResult(successful=False, reason=reason)
            return response
        decision = decide(self._values(changes))
        response.result = SetParametersResult(
            successful=decision.successful,
            reason=refusal_reason(changes, decision) or (
                decision.result.reason if decision.result else ''))
        return response

    # --- the loop ----------------------------------------------------------------------------

    @quiet_on_shutdown
    def _on_state(self, msg: JointState) -> None:
        self.stats['states'] += 1
        state = read_joint_state(msg.name, msg.position, msg.velocity)
        if isinstance(state, str):
            self.stats['invalid_states'] += 1
            self.get_logger().warning(f'joint state ignored: {state}',
                                      throttle_duration_sec=WARN_PERIOD_S)
            return
        try:
            u = self.decision.law.evaluate(*state)
            finite = math.isfinite(u[0]) and math.isfinite(u[1])
        except (ArithmeticError, ValueError) as err:  # math.cos of an overflowing angle
            u, finite = err, False
        if not finite:
            self.stats['nonfinite_commands'] += 1
            self.get_logger().error(f'law returned a non-finite command ({u}) for the state '
                                    f'{msg.position.tolist()}, {msg.velocity.tolist()}: not '
                                    'published', throttle_duration_sec=WARN_PERIOD_S)
            return
        # the layout names the state answered, by stamp and digest: the plant drops late
        # answers (lockstep) and answers to another plant's state (both modes)
        stamp = msg.header.stamp
        out = self._command  # one message, refilled: rclpy serializes it inside publish()
        out.layout.dim[0].label = stamp_label(stamp.sec, stamp.nanosec,
                                              state_digest(msg.position, msg.velocity))
        out.data[0], out.data[1] = float(u[0]), float(u[1])
        self._cmd_pub.publish(out)
        self.stats['commands'] += 1

    @quiet_on_shutdown
    def _check_graph(self) -> None:
        if self._duplicates.poll():
            self._publish_diagnostics()  # a duplicate is on /diagnostics at once

    def flushed_on_exit(self) -> list:
        """Return the writer whose readers take every command before the controller leaves."""
        return [self._cmd_pub]

    @quiet_on_shutdown
    def _publish_diagnostics(self) -> None:
        result = self.decision.result
        cfg = self.decision.config
        status = DiagnosticStatus(name=f'{self.get_fully_qualified_name().lstrip("/")}: gain '
                                       'conditions', hardware_id='planar_arm')
        status.level = DiagnosticStatus.OK if result.accepted else DiagnosticStatus.WARN
        status.message = result.reason
        if self._duplicates.problems:
            status.level = DiagnosticStatus.ERROR
            status.message = 'duplicate: ' + '; '.join(self._duplicates.problems)
        values = {'control_law': cfg.law, 'conditions_met': result.accepted,
                  'enforce_conditions': cfg.enforce, 'kp': cfg.kp.ravel().tolist(),
                  'kv': cfg.kv.ravel().tolist(), 'kp_eigenvalues': result.kp_eigenvalues,
                  'kv_eigenvalues': result.kv_eigenvalues, 'k_g': result.k_g, 'k_c': result.k_c}
        for c in result.checks:
            values[f'eq. {c.equation}: {c.condition}'] = (
                f'{"holds" if c.holds else "BROKEN"}; value {c.value}, bound {c.bound}, '
                f'margin {c.margin}')
        values.update(self.stats)
        self._diag_pub.publish(diagnostics(self, status, values))


def main(args: Sequence[str] | None = None) -> int:
    return run(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
