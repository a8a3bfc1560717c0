"""``ros2 run planar_arm_sim controller``: the paper's four laws (``planar_arm_controller``).

Subscribes ``joint_states`` (the ``joints`` mapped by name, others ignored), publishes
``effort_controller/commands`` once per state, ``data[i]`` the effort of ``joints[i]`` (both
node-relative). Every change of the law, the gains, the velocity bound or the model
goes through the gain validator first: with ``enforce_conditions`` (default) a change that breaks
the law's conditions is refused with the validator's reason and nothing changes.
``~/validate_gains`` (SetParametersAtomically) answers the same question without applying
anything.
"""

from __future__ import annotations

import math
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from planar_arm_sim.core.controller import (
    controller_parameters, decide, Decision, GAIN_COORDINATES_PARAMETER, read_joint_angles,
    read_joint_state, UrdfContext)
from planar_arm_sim.core.names import (
    COMMANDS_TOPIC, CONTROLLER_NODE as NODE_NAME, DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC,
    stamp_label, state_id)
from planar_arm_sim.core.params import ARM_PARAMETERS, arm_summary
from planar_arm_sim.errors import ConfigError, StartupError
from planar_arm_sim.ros.clocks import follow_stamps, steady_clock
from planar_arm_sim.ros.diagnostics import diagnostics
from planar_arm_sim.ros.duplicates import DuplicateWatch
from planar_arm_sim.ros.qos import COMMAND_QOS, NEWEST_STATE_QOS
from planar_arm_sim.ros.ros_params import TableParameters
from planar_arm_sim.ros.run import ProcessNode, quiet_on_shutdown, run

WARN_PERIOD_S = 2.0
GRAPH_CHECK_S = 0.5  # a second controller or plant is reported within this


def refusal_reason(params: Sequence[Parameter], decision: Decision) -> str:
    """decide()'s reason; a well-formed change the conditions refuse also says which it was."""
    if decision.successful or decision.config is None:
        return decision.reason  # ConfigError: names the parameter already
    values = [(p.name, p.value.tolist() if hasattr(p.value, 'tolist') else p.value)
              for p in params]
    changed = ', '.join(f'{name} = {value!r}' for name, value in values)
    return f'{changed} refused: {decision.reason}'


class ControllerNode(TableParameters, ProcessNode):

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.stats = {'states': 0, 'commands': 0, 'invalid_states': 0, 'nonfinite_commands': 0,
                      'refused_changes': 0}
        # the arm first: it sizes the gains, q_desired and joints
        self.declare_parameter_table((*ARM_PARAMETERS, GAIN_COORDINATES_PARAMETER))
        try:
            self.urdf = UrdfContext.from_values(self._values())  # None: the paper's arm
        except ConfigError as err:
            raise StartupError(f'{NODE_NAME}: refusing to start: {err}') from None
        self.declare_parameter_table(controller_parameters(self.urdf and self.urdf.arm))
        # The node's clock is the sim time of the state it answered last, without /clock
        self._answered = (0, 0)  # the stamp (sec, nanosec) of that state
        self._follow = follow_stamps(self.get_clock())

        decision = decide(self._values(), self.urdf)
        if not decision.successful:
            raise StartupError(f'{NODE_NAME}: refusing to start: {decision.reason}')
        self._apply(decision)
        self._joints = list(decision.config.joints)  # read-only: fixed for the node's life
        n = len(self._joints)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._cmd_pub = self.create_publisher(Float64MultiArray, COMMANDS_TOPIC, COMMAND_QOS)
        self._command = Float64MultiArray(
            layout=MultiArrayLayout(dim=[MultiArrayDimension(size=n, stride=n)]),
            data=[0.0] * n)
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
            f'enforce_conditions {cfg.enforce}, joints {self._joints}, '
            f'{arm_summary(self.urdf and self.urdf.arm)}; {decision.result.reason}')

    # --- parameters ------------------------------------------------------------------------

    def _values(self, changes: Sequence[Parameter] = ()) -> dict:
        return self.parameter_values(changes)

    def _apply(self, decision: Decision) -> None:
        self.decision = decision
        if decision.reason:
            self.get_logger().warning(decision.reason)

    def parameters_refused(self) -> None:
        self.stats['refused_changes'] += 1

    def _on_set_parameters(self, params: Sequence[Parameter]) -> SetParametersResult:
        # Validate only: no side effects here (the change may still be refused by another check)
        # but the clock: the ParameterEvent rclpy publishes next is stamped with it.
        self._follow(*self._answered)
        decision = decide(self._values(params), self.urdf)
        return SetParametersResult(successful=decision.successful,
                                   reason=refusal_reason(params, decision))

    def _on_parameters_set(self, params: Sequence[Parameter]) -> None:
        changed = self.applied_changes()
        if not changed:
            return  # set to the values it has: nothing to apply or to log
        decision = decide(self._values(), self.urdf)
        self._apply(decision)
        applied = ', '.join(f'{name}={value}' for name, value in changed.items())
        self.get_logger().info(f'applied {applied}; {decision.result.reason}')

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
        changes, reason = self.changes_and_refusal(changes)
        if reason:
            response.result = SetParametersResult(successful=False, reason=reason)
            return response
        decision = decide(self._values(changes), self.urdf)
        response.result = SetParametersResult(
            successful=decision.successful,
            reason=refusal_reason(changes, decision) or (
                decision.result.reason if decision.result else ''))
        return response

    # --- the loop ----------------------------------------------------------------------------

    @quiet_on_shutdown
    def _on_state(self, msg: JointState) -> None:
        self.stats['states'] += 1
        state = (read_joint_state if self.urdf is None else read_joint_angles)(
            msg.name, msg.position, msg.velocity, self._joints)
        if isinstance(state, str):
            self.stats['invalid_states'] += 1
            self.get_logger().warning(f'joint state ignored: {state}',
                                      throttle_duration_sec=WARN_PERIOD_S)
            return
        try:
            u = self.decision.law.evaluate(*state)
            finite = all(map(math.isfinite, u))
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
        self._answered = (stamp.sec, stamp.nanosec)
        out = self._command  # one message, refilled: rclpy serializes it inside publish()
        out.layout.dim[0].label = stamp_label(stamp.sec, stamp.nanosec,
                                              state_id(msg.position, msg.velocity))
        data = out.data
        for i, v in enumerate(u):
            data[i] = float(v)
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
        self._follow(*self._answered)
        result = self.decision.result
        cfg = self.decision.config
        status = DiagnosticStatus(name=f'{self.get_fully_qualified_name().lstrip("/")}: gain '
                                       'conditions')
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
