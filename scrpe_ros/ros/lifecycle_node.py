# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe_lifecycle_node``: scrpe_node as a managed (lifecycle) node.

Same parameters, topics and services as :mod:`scrpe_ros.ros.node` (node name
``scrpe_node``); it starts unconfigured, and ``~/change_state``
(lifecycle_msgs/srv/ChangeState) moves it: configure checks every parameter and loads
the model, activate starts correcting, deactivate stops it, cleanup releases the model.
"""

import functools

from lifecycle_msgs.msg import Transition
from rclpy.exceptions import ParameterException
from rclpy.lifecycle import LifecycleNodeMixin, TransitionCallbackReturn

from .node import HELP, prepare_process, ScrpeNode
from .spin import spin_until_shutdown

LIFECYCLE_HELP = """
scrpe_lifecycle_node: scrpe_node as a managed node (node name scrpe_node). It starts
unconfigured; configure (lifecycle_msgs/srv/ChangeState on ~/change_state) checks the
parameters and loads the model, activate starts correcting, deactivate stops it,
cleanup releases the model. Everything else is scrpe_node's:
"""
#: The lifecycle transitions by id, for messages (lifecycle_msgs/Transition's constants).
TRANSITION_LABELS = {getattr(Transition, name): name[len('TRANSITION_'):].lower()
                     for name in dir(Transition)
                     if name.startswith('TRANSITION_') and name.isupper()}


class ScrpeLifecycleNode(LifecycleNodeMixin, ScrpeNode):
    """
    scrpe_node as a managed (lifecycle) node: same parameters, topics and service.

    configure checks every parameter and loads (or derives) the model, creating the
    topics and the service (a failure leaves it unconfigured, the reason logged);
    activate starts correcting; deactivate stops it (joint states ignored,
    /diagnostics says inactive); cleanup releases the model and the topics.
    """

    BRING_UP_AT_START = False

    def __init__(self, **kwargs):
        ScrpeNode.__init__(self, **kwargs)
        LifecycleNodeMixin.__init__(self, enable_communication_interface=True)
        change_state = self._service_change_state
        change_state.callback = functools.partial(self._refuse_unavailable,
                                                  change_state.callback)
        self._answer_later_all()
        # The lifecycle services (and the parameter ones) outlive every cleanup.
        self._kept = self._entity_ids()

    def _refuse_unavailable(self, change_state, request, response):
        """
        ~/change_state: answer ``success: false`` to a transition the state has not.

        rclpy triggers a transition asked for by id without looking whether the current
        state has it, and rcl's "Transition is not registered" ends the process; rclcpp
        nodes (and rclpy by label) answer false and stay in the state.
        """
        transition = request.transition
        state = self._state_machine.current_state[1]
        available = {t[0] for t in self._state_machine.available_transitions}
        if not transition.label and transition.id not in available:
            self._log.warning(f'transition {TRANSITION_LABELS.get(transition.id, "?")} '
                              f'({transition.id}) refused: not available in state {state}')
            response.success = False
            return response
        return change_state(request, response)

    def on_configure(self, state) -> TransitionCallbackReturn:
        self._reread_errors = True
        try:
            self._bring_up()
        except (ValueError, OSError, ParameterException, RuntimeError) as exc:
            # RuntimeError: rclpy's word for a bad qos_overrides value.
            self._log.error(f'configure failed: {exc}')
            self._tear_down()
            return TransitionCallbackReturn.FAILURE
        except Exception as exc:  # noqa: B902 (rclpy would turn it into ERROR, unlogged)
            self._log.error(f'configure failed: {type(exc).__name__}: {exc}')
            self._tear_down()
            return TransitionCallbackReturn.FAILURE
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        ignored = self._set_active(True)
        self._log.info(f'active: correcting joint states ({ignored} joint state'
                       f'{"" if ignored == 1 else "s"} ignored while inactive)')
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._set_active(False)
        self._log.info('inactive: joint states ignored')
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._tear_down()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._set_active(False)
        self._tear_down()
        return TransitionCallbackReturn.SUCCESS


def main(args=None) -> int:
    """Run the lifecycle node (unconfigured until configure) until Ctrl-C or SIGTERM."""
    prepare_process()
    return spin_until_shutdown(ScrpeLifecycleNode, 'scrpe_lifecycle_node', args,
                               LIFECYCLE_HELP + HELP)
