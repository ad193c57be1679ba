# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Service answers sent later, from another thread, and sent again until they can go.

rclpy's executors (the EventsExecutor too) run a service's callback and send what it
returns with ``service.send_response(response, header)``; they have no way for a
callback to answer after it returned. :func:`answer_later` wraps that method of one
service: a callback that returns a :class:`LaterAnswer` has its answer sent when
:meth:`LaterAnswer.send` is called (on any thread), so that slow work (writing a
file) can finish before the answer without holding up the executor.

The wrapper also keeps answers that rmw_fastrtps drops: it sends a response only to a
caller whose response reader it has matched, waits 100 ms for that, then drops the
response with the warning "failed to send response (timeout): client will not receive
response". When many callers start at once (fifty ``scrpe update-errors``, say),
discovery lags that much and callers wait in vain for answers to
requests that were served (and updates that were applied). :class:`Resender` sends such
an answer again, every :data:`RESEND_PERIOD_S`, until it goes or :data:`RESEND_S` passed.
"""

import collections
import threading
import time
import warnings

#: Seconds a dropped answer is sent again for (the callers' own timeouts are shorter).
RESEND_S = 30.0
#: Seconds between two attempts.
RESEND_PERIOD_S = 0.05
#: What rmw says when it drops a response (its caller's reader is not matched yet).
UNMATCHED = 'client will not receive response'
# catch_warnings swaps the process's warning filters: one sender at a time.
_SEND_LOCK = threading.Lock()


def try_send(send_response, response, header) -> bool:
    """Send one response; False when rmw dropped it for a caller it has not matched yet."""
    with _SEND_LOCK, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        send_response(response, header)
    dropped = False
    for warning in caught:
        if UNMATCHED in str(warning.message):
            dropped = True
        else:
            warnings.warn_explicit(warning.message, warning.category, warning.filename,
                                   warning.lineno)
    return not dropped


class Resender:
    """A thread that sends dropped answers again until they go (``log``: one line each)."""

    def __init__(self, log):
        self._log = log
        self._condition = threading.Condition()
        self._waiting = collections.deque()
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name='resend_answers', daemon=True)
        self._thread.start()

    def deliver(self, send_response, response, header) -> None:
        """Send ``response`` now, or keep sending it until it goes."""
        if try_send(send_response, response, header):
            return
        with self._condition:
            self._waiting.append((send_response, response, header,
                                  time.monotonic() + RESEND_S))
            self._condition.notify_all()

    def stop(self) -> None:
        """Give up on the answers still waiting and end the thread."""
        with self._condition:
            self._stopping = True
            self._condition.notify_all()
        self._thread.join(2.0)

    def _run(self) -> None:
        while True:
            with self._condition:
                self._condition.wait_for(lambda: self._stopping or self._waiting)
                if self._stopping:
                    return
                waiting, self._waiting = list(self._waiting), collections.deque()
            kept = []
            for send_response, response, header, deadline in waiting:
                try:
                    sent = try_send(send_response, response, header)
                except Exception:  # noqa: B902 (the service went away: nobody to answer)
                    continue
                if sent:
                    continue
                if time.monotonic() < deadline:
                    kept.append((send_response, response, header, deadline))
                else:
                    self._log.warning(f'an answer could not be delivered within {RESEND_S:g} '
                                      's (its caller was never matched)')
            with self._condition:
                self._waiting.extendleft(reversed(kept))
                if kept:
                    self._condition.wait(RESEND_PERIOD_S)


class LaterAnswer:
    """A response that is sent when both the executor handed it on and :meth:`send` came."""

    def __init__(self, response):
        self.response = response
        self._lock = threading.Lock()
        self._send = None
        self._ready = False

    def _handed_on(self, send) -> None:
        with self._lock:
            self._send = send
            ready = self._ready
        if ready:
            send(self.response)

    def send(self) -> None:
        """Send :attr:`response` (filled in by now); call once, from any thread."""
        with self._lock:
            self._ready = True
            send = self._send
        if send is not None:
            send(self.response)


def answer_later(service, resender: Resender) -> None:
    """
    Let the callback of ``service`` (an rclpy Service) return a :class:`LaterAnswer`.

    Every answer of ``service`` goes through ``resender`` (sent again while dropped).
    Wrapping a service twice changes nothing.
    """
    if getattr(service, '_answers_later', False):
        return
    send_response = service.send_response

    def send_or_wait(response, header) -> None:
        if isinstance(response, LaterAnswer):
            response._handed_on(lambda filled: resender.deliver(send_response, filled, header))
        else:
            resender.deliver(send_response, response, header)

    service.send_response = send_or_wait
    service._answers_later = True
