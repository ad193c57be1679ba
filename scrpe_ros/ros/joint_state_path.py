# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's hot path: one serialised JointState in, the outputs with subscribers out.

decode (:class:`~scrpe_ros.correction.cdr.JointStateDecoder`) -> merge by name and record
(:class:`~scrpe_ros.correction.pose_corrector.PoseCorrector`) -> encode (:func:`output_encoders`)
and
publish, bytes in and bytes out. Nothing here logs per state or builds a message: a
problem is counted (:class:`~scrpe_ros.correction.health.StreamHealth`) and named by a throttled
warning; only the outputs somebody subscribes to are encoded and written.
"""

import time
from typing import Callable, Optional, Sequence, Tuple

from ..correction import cdr
from ..correction.cdr import JointStateDecoder
from ..correction.health import StreamHealth
from ..correction.outputs import OUTPUTS
from ..correction.pose_corrector import PoseCorrector, SkippedJointState, STALE

#: encode(sec, nanosec, values) -> CDR bytes, and the slice of the pose record it carries.
OutputEncoder = Tuple[Callable[[int, int, Sequence[float]], bytes], int, int]


def output_encoders(frame: str) -> Tuple[OutputEncoder, ...]:
    """
    Return the encoder of each output for ``frame`` (``OUTPUTS`` order).

    ``OUTPUTS`` is :data:`scrpe_ros.correction.outputs.OUTPUTS`.

    The outputs go out as the CDR bytes scrpe bag writes: the same bytes, without
    building and converting four messages a state. The frame_id is fixed in them; each
    output carries its table row's slice of the pose record.
    """
    return tuple((encoder.encode_one, output.start, output.stop)
                 for encoder, output in zip(cdr.output_encoders(frame), OUTPUTS))


class JointStatePath:
    """
    decode -> merge -> record -> encode/publish, for the node's ``joint_states``.

    ``outputs`` are the publishers of the outputs (:data:`scrpe_ros.correction.outputs.OUTPUTS`
    order);
    ``warn(text)`` names a rejected state (throttled by the caller);
    ``make_markers(frame)`` returns the ~/markers stream of a frame (None: no markers).
    :meth:`use` sets the corrector and the frame, :meth:`refresh` which outputs are
    written.
    """

    def __init__(self, outputs: Sequence, health: StreamHealth, warn: Callable[[str], None],
                 make_markers: Optional[Callable[[str], object]] = None):
        self._outputs = tuple(outputs)
        self._health = health
        self._warn = warn
        self._make_markers = make_markers
        self._decode = JointStateDecoder()
        self._corrector: Optional[PoseCorrector] = None
        self._steps = ()
        self._markers_stream = None
        self.frame = ''
        #: (publish, encode, start, stop) of each output that has subscribers.
        self.plan = ()
        #: The marker stream, while ~/markers has subscribers (else None).
        self.markers = None
        #: Whether states are corrected (a lifecycle node's activate / deactivate).
        self.active = True
        #: Joint states that came while not :attr:`active` (the node resets it).
        self.ignored = 0

    def use(self, corrector: PoseCorrector, frame: str) -> None:
        """Correct with ``corrector`` from the next state on, outputs labelled ``frame``."""
        if frame != self.frame:
            self._steps = tuple((publisher, encode, start, stop) for publisher,
                                (encode, start, stop) in zip(self._outputs,
                                                             output_encoders(frame)))
            self.frame = frame
            if self._make_markers is not None:
                self._markers_stream = self._make_markers(frame)
        self._corrector = corrector
        self.refresh()

    def use_markers(self, make_markers: Optional[Callable[[str], object]]) -> None:
        """Make the ~/markers stream with ``make_markers`` (None: no markers) from now on."""
        self._make_markers = make_markers
        self._markers_stream = make_markers(self.frame) \
            if make_markers is not None and self.frame else None
        self.refresh()

    def refresh(self) -> None:
        """Write only the outputs (and markers) that have subscribers from now on."""
        self.plan = tuple((publisher.publish, encode, start, stop)
                          for publisher, encode, start, stop in self._steps
                          if publisher.get_subscription_count())
        stream = self._markers_stream
        self.markers = stream if stream is not None and stream.listened() else None

    def on_joint_state(self, raw: bytes) -> None:
        """One serialised JointState in, the outputs with subscribers out as CDR bytes."""
        if not self.active:
            self.ignored += 1
            return
        corrector = self._corrector
        if corrector is None:
            return
        try:
            sec, nanosec, names, positions = self._decode(raw)
            q = corrector.merge(names, positions, sec * 1_000_000_000 + nanosec)
        except SkippedJointState as skipped:
            # A gripper's message, or a state that waits for a joint: not an error.
            if skipped.reason == STALE:
                self._health.stale()
            return
        except ValueError as exc:  # BadJointState, or bytes that do not decode
            self._health.reject()
            self._warn(f'joint state ignored: {exc}')
            return
        record = corrector.record(q)
        for publish, encode, start, stop in self.plan:
            publish(encode(sec, nanosec, record[start:stop]))
        now = time.monotonic()
        self._health.accept(record, now)
        markers = self.markers
        if markers is not None:
            markers.offer(record, sec, nanosec, now)
