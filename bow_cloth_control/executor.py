"""A single-threaded rclpy executor that keeps its wait set between waits.

rclpy's ``SingleThreadedExecutor`` gathers every entity of every node, enters each handle's context and builds a
new wait set before each wait, then runs each callback as a ``Task`` whose guard-condition triggers wake it once
more for nothing: with the ~20–40 entities of one of our nodes (parameter services and QoS event handlers
included) that is ~0.5–1 ms of Python per message, far more than the callbacks' own work.

:class:`LeanExecutor` builds the entity lists, the handles' contexts and the wait set only when the nodes'
entities change (rclpy wakes the executor whenever one is created or destroyed), and calls a plain subscription's
or timer's callback directly. QoS event handlers (an incompatible profile, a mismatched type) are waited on at
most every ``EVENT_POLL`` (their events stay pending until taken). Everything else (services, clients and their
futures, guard conditions, other waitables, coroutine callbacks) runs through rclpy's own handlers, and while
any of those is in progress every entity goes through rclpy's callback-group checks, so callback groups,
``spin_until_future_complete`` and coroutines behave as in rclpy.
"""

from __future__ import annotations

import inspect
import threading
import time
from contextlib import ExitStack

from rclpy.event_handler import EventHandler
from rclpy.exceptions import InvalidHandle
from rclpy.executors import (
    ConditionReachedException,
    ExternalShutdownException,
    ShutdownException,
    SingleThreadedExecutor,
    TimeoutException,
    TimeoutObject,
)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from rclpy.utilities import timeout_sec_to_nsec

# [s] QoS event handlers (two per publisher and subscription: ~20 in one of our nodes) are waited on once per
# EVENT_POLL at most: in every wait, adding and checking them cost more than a message's whole callback
EVENT_POLL = 0.1
_KINDS = ("subscriptions", "timers", "clients", "services", "guards", "waitables")
_COUNTS = ("num_subscriptions", "num_guard_conditions", "num_timers", "num_clients", "num_services", "num_events")


class _Direct:
    """A ready subscription's or timer's work, called in place of a ``Task`` (raises what the callback raises)."""

    __slots__ = ("run",)

    def __init__(self, run):
        self.run = run

    def __call__(self):
        self.run()

    def exception(self):
        return None

    def result(self):
        return None


def _take_and_call(sub):
    def run():
        try:
            msg_info = sub.handle.take_message(sub.msg_type, sub.raw)
        except InvalidHandle:  # destroyed since the wait
            return
        if msg_info is not None:
            if sub._callback_type is Subscription.CallbackType.MessageOnly:
                sub.callback(msg_info[0])
            else:
                sub.callback(*msg_info)
    return run


def _fire(tmr):
    def run():
        try:
            tmr.handle.call_timer()
        except InvalidHandle:
            return
        tmr.callback()
    return run


class _Entities:
    """The entities of a set of nodes, their handles held while this lives, and one wait set sized for them."""

    def __init__(self, nodes, context):
        self.nodes = tuple(nodes)
        self.signature = signature(self.nodes)
        self.stack = ExitStack()
        self.lists = {kind: [] for kind in _KINDS}  # kind -> [(entity, node)]
        self.handles = {kind: [] for kind in _KINDS[:5]}  # kind -> [handle], in wait-set order
        self.by_pointer = {}  # handle pointer -> (entity, node, direct _Direct or None)
        for node in self.nodes:
            for kind in _KINDS:
                for entity in getattr(node, kind):
                    try:
                        self.stack.enter_context(entity if kind == "waitables" else entity.handle)
                    except InvalidHandle:
                        continue  # destroyed meanwhile: its node's wake-up brings a rebuild
                    self.lists[kind].append((entity, node))
                    if kind != "waitables":
                        self.handles[kind].append(entity.handle)
                        self.by_pointer[entity.handle.pointer] = (entity, node, _direct(kind, entity))
        self.other_waitables = [(w, node) for w, node in self.lists["waitables"] if not isinstance(w, EventHandler)]
        counts = [len(self.lists["subscriptions"]), len(self.lists["guards"]) + 2, len(self.lists["timers"]) + 1,
                  len(self.lists["clients"]), len(self.lists["services"]), 0]  # +2 guards, +1 timeout timer
        for w, _ in self.lists["waitables"]:  # a waitable may hold several rcl entities
            n = w.get_num_entities()
            counts = [c + getattr(n, k) for c, k in zip(counts, _COUNTS)]
        self.wait_set = _rclpy.WaitSet(*counts, context.handle)

    def close(self) -> None:
        self.stack.close()


def _direct(kind: str, entity):
    """The direct call for a plain subscription or timer; None where rclpy's handler is needed."""
    if kind not in ("subscriptions", "timers") or inspect.iscoroutinefunction(entity.callback):
        return None
    return _Direct(_take_and_call(entity) if kind == "subscriptions" else _fire(entity))


def _timer_ready(tmr) -> bool:
    try:
        return tmr.handle.is_timer_ready()
    except InvalidHandle:
        return False


def signature(nodes) -> tuple:
    """Every entity of ``nodes``, in order: equal tuples mean an unchanged wait set (compared by identity)."""
    return tuple(nodes) + tuple(tuple(getattr(node, kind)) for node in nodes for kind in _KINDS)


class LeanExecutor(SingleThreadedExecutor):
    """``SingleThreadedExecutor`` that rebuilds its wait set only when the nodes' entities change."""

    def __init__(self, *, context=None):
        super().__init__(context=context)
        self._entities: _Entities | None = None
        self._check = True  # re-read the nodes' entities before the next wait
        # held by the spinning thread from gathering the entities to reading what is ready: whoever releases
        # the handles takes it first, so no handle is released (and maybe destroyed) under rcl_wait
        self._busy = threading.Lock()
        self._next_events = 0.0  # [s] steady: the next wait that includes the QoS event handlers

    def add_node(self, node) -> bool:
        self._check = True
        return super().add_node(node)

    def wake(self) -> None:
        self._check = True  # rclpy's nodes call this whenever they make or destroy an entity
        super().wake()

    def remove_node(self, node) -> None:
        self._check = True  # the next wait drops its handles (a destroyed node's own wait until then)
        super().remove_node(node)

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        done = super().shutdown(timeout_sec)
        if self._busy.acquire(timeout=5.0 if timeout_sec is None or timeout_sec < 0 else timeout_sec):
            try:
                self._release()
            finally:
                self._busy.release()
        return done

    def _release(self) -> None:
        entities, self._entities, self._check = self._entities, None, True
        if entities is not None:
            entities.close()

    def _current(self, nodes) -> _Entities:
        """The kept entities, rebuilt if a node or an entity came or went (caller holds ``_busy``)."""
        e = self._entities
        if e is not None and not self._check and tuple(nodes) == e.nodes:
            return e
        self._check = False
        if e is None or signature(nodes) != e.signature:
            self._release()
            self._check = False
            self._entities = e = _Entities(nodes, self._context)
        return e

    def _wait_for_ready_callbacks(self, timeout_sec=None, nodes=None, condition=lambda: False):
        """As rclpy's, on the kept wait set; yields ``(handler, entity, node)`` with ``handler()`` to run."""
        timeout_nsec = timeout_sec_to_nsec(timeout_sec.timeout if isinstance(timeout_sec, TimeoutObject)
                                           else timeout_sec)
        timeout_timer = None
        if timeout_nsec > 0:
            timeout_timer = Timer(None, None, timeout_nsec, self._clock, context=self._context)
        try:
            yield from self._wait(timeout_nsec, timeout_timer, nodes, condition)
        finally:
            if timeout_timer is not None:
                timeout_timer.destroy()

    def _wait(self, timeout_nsec, timeout_timer, nodes, condition):
        yielded = False
        while not yielded and not self._is_shutdown and not condition():
            nodes_to_use = self.get_nodes() if nodes is None else nodes
            with self._tasks_lock:
                tasks = list(self._tasks)
            if tasks:  # tasks in progress (coroutines, futures' callbacks) first, as rclpy does
                for task, entity, node in reversed(tasks):
                    if not task.executing() and not task.done() and (node is None or node in nodes_to_use):
                        yielded = True
                        yield task, entity, node
                with self._tasks_lock:
                    self._tasks = [t for t in self._tasks if not t[0].done() and not t[0].cancelled()]
                    busy = bool(self._tasks)  # then callback groups and pending handlers decide, as in rclpy
            else:
                busy = False

            with self._busy:
                if self._is_shutdown:
                    break
                e = self._current(nodes_to_use)
                ready, guards = self._wait_on(e, busy, timeout_nsec, timeout_timer)
            subs_ready, timers_ready, clients_ready, services_ready, waitables_ready = ready
            for w, node in waitables_ready:
                yielded = True
                yield self._make_handler(w, node, self._take_waitable), w, node
            by_pointer = e.by_pointer
            for ptrs, take in ((timers_ready, self._take_timer), (subs_ready, self._take_subscription)):
                for ptr in ptrs:
                    hit = by_pointer.get(ptr)
                    if hit is None:
                        continue
                    entity, node, direct = hit
                    if take is self._take_timer and not _timer_ready(entity):
                        continue  # rcl reports cancelled timers as ready
                    if direct is not None and not busy:
                        yielded = True
                        yield direct, entity, node
                    elif entity.callback_group.can_execute(entity):
                        yielded = True
                        yield self._make_handler(entity, node, take), entity, node
            for gc, node in guards:
                if gc._executor_triggered and gc.callback_group.can_execute(gc):
                    yielded = True
                    yield self._make_handler(gc, node, self._take_guard_condition), gc, node
            for ptrs, take in ((clients_ready, self._take_client), (services_ready, self._take_service)):
                for ptr in ptrs:
                    hit = by_pointer.get(ptr)
                    if hit is not None and hit[0].callback_group.can_execute(hit[0]):
                        yielded = True
                        yield self._make_handler(hit[0], hit[1], take), hit[0], hit[1]
            if timeout_nsec == 0 or (timeout_timer is not None and timeout_timer.handle.pointer in timers_ready):
                raise TimeoutException()
        if self._is_shutdown:
            raise ShutdownException()
        if condition():
            raise ConditionReachedException()

    def _wait_on(self, e: _Entities, busy: bool, timeout_nsec: int, timeout_timer):
        """Fill the kept wait set (only what may execute when tasks are in progress), wait, and read what is
        ready: ``(subs, timers, clients, services, waitables)``, and the guards waited on."""
        ws = e.wait_set
        ws.clear_entities()
        lists, handles = e.lists, e.handles
        if busy:
            can = self.can_execute
            for kind, add in (("subscriptions", ws.add_subscription), ("clients", ws.add_client),
                              ("services", ws.add_service), ("timers", ws.add_timer)):
                for entity, _ in lists[kind]:
                    if can(entity):
                        add(entity.handle)
            guards = [(gc, node) for gc, node in lists["guards"] if can(gc)]
            waitables = [(w, node) for w, node in lists["waitables"] if can(w)]
        else:
            for h in handles["subscriptions"]:
                ws.add_subscription(h)
            for h in handles["clients"]:
                ws.add_client(h)
            for h in handles["services"]:
                ws.add_service(h)
            for h in handles["timers"]:
                ws.add_timer(h)
            guards, waitables = lists["guards"], lists["waitables"]
        if waitables and time.monotonic() >= self._next_events:
            self._next_events = time.monotonic() + EVENT_POLL
        elif busy:  # QoS events (an incompatible profile, a type mismatch) stay pending until taken: seen soon enough
            waitables = [(w, node) for w, node in waitables if not isinstance(w, EventHandler)]
        else:
            waitables = e.other_waitables
        for gc, _ in guards:
            if gc._executor_triggered:  # triggered but not handled: again
                gc.trigger()
            ws.add_guard_condition(gc.handle)
        for w, _ in waitables:
            try:
                w.add_to_wait_set(ws)
            except InvalidHandle:  # destroyed with its publisher or subscription: gone at the next rebuild
                self._check = True
        with ExitStack() as per_wait:
            if timeout_timer is not None:
                per_wait.enter_context(timeout_timer.handle)
                ws.add_timer(timeout_timer.handle)
            # shutdown() destroys these two at once: held, they live until this wait is over (as in rclpy)
            for gc in (self._guard, self._sigint_gc):
                per_wait.enter_context(gc.handle)
                ws.add_guard_condition(gc.handle)
            per_wait.enter_context(self._context.handle)
            ws.wait(timeout_nsec)
            if self._is_shutdown:
                raise ShutdownException()
            if not self._context.ok():
                raise ExternalShutdownException()
            subs_ready = ws.get_ready_entities("subscription")
            guards_ready = ws.get_ready_entities("guard_condition")
            timers_ready = ws.get_ready_entities("timer")
            clients_ready = ws.get_ready_entities("client")
            services_ready = ws.get_ready_entities("service")
            if self._guard.handle.pointer in guards_ready:
                self._check = True  # an entity or a node came or went, or a task was made
            for gc, _ in guards:
                if gc.handle.pointer in guards_ready:
                    gc._executor_triggered = True
            waitables_ready = [(w, node) for w, node in waitables
                               if w.is_ready(ws) and w.callback_group.can_execute(w)]
        return (subs_ready, timers_ready, clients_ready, services_ready, waitables_ready), guards
