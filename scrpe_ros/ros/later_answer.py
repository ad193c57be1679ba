"""
Service answers sent later, from another thread, while the executor goes on.

rclpy's executors (the EventsExecutor too) run a service's callback and send what it
returns with ``service.send_response(response, header)``; they have no way for a
callback to answer after it returned. :func:`answer_later` wraps that method of one
service: a callback that returns a :class:`LaterAnswer` has its answer sent when
:meth:`LaterAnswer.send` is called (on any thread), so that slow work (writing a
file) can finish before the answer without holding up the executor.
"""

import threading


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


def answer_later(service) -> None:
    """Let the callback of ``service`` (an rclpy Service) return a :class:`LaterAnswer`."""
    send_response = service.send_response

    def send_or_wait(response, header) -> None:
        if isinstance(response, LaterAnswer):
            response._handed_on(lambda filled: send_response(filled, header))
        else:
            send_response(response, header)

    service.send_response = send_or_wait
