"""Take a subscription's messages with the gid of the publisher that sent each one.

rclpy (Jazzy) hands a subscription's callback the message and, at most, its timestamps and sequence
numbers: not the publisher's gid, which rcl's ``rmw_message_info_t`` carries. :class:`GidReader`
takes the messages itself, through rcl's public C API (``rcl_take_serialized_message``, by ctypes,
on the subscription's rcl handle): the serialized message (CDR bytes, as a raw rclpy subscription
gets them) and the 16 bytes of ``publisher_gid``, which are the ``endpoint_gid`` the graph lists
for that publisher (``node.get_publishers_info_by_topic``). The plant's command topic is read so
(:mod:`susp_ros.ros.runtime.command_source` says whose commands are applied).

The reader's subscription is no executor's: no executor takes its messages (they would lose the
gid). It is a ``Waitable`` of its node, which every rclpy executor runs (the EventsExecutor calls
``take_data`` when a message arrives), and it takes the form of a subscription that
:func:`~susp_ros.ros.runtime.spin.take_waiting` reads (``handle``, ``callback``): on the node's
``polled`` list, where the spin clock's loop and ``drain`` take from. Per message: one take (the
buffer is the reader's, reused), the bytes of the message, and a 16-byte compare with the gid of
the message before in place (the gid's own bytes are made only when it changes).

Layouts: ``rmw_message_info_t`` and ``rmw_gid_t`` of rmw (Jazzy: ``RMW_GID_STORAGE_SIZE`` 16),
``rcutils_uint8_array_t`` and ``rcutils_allocator_t`` of rcutils; ``test/test_command_source.py`` checks
them against a live publisher's gid.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
from collections.abc import Callable

from rclpy.waitable import NumberOfEntities, Waitable

from susp_ros.ros.runtime.rclpy_private import unlisted

GID_BYTES = 16
RCL_RET_OK = 0
INITIAL_CAPACITY = 1024  # bytes of the reader's buffer (rmw grows it for a larger message)


class _Allocator(ctypes.Structure):
    _fields_ = [("allocate", ctypes.c_void_p), ("deallocate", ctypes.c_void_p), ("reallocate", ctypes.c_void_p),
                ("zero_allocate", ctypes.c_void_p), ("state", ctypes.c_void_p)]


class _Bytes(ctypes.Structure):  # rcutils_uint8_array_t = rcl_serialized_message_t
    _fields_ = [("buffer", ctypes.c_void_p), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


class _Gid(ctypes.Structure):
    _fields_ = [("implementation_identifier", ctypes.c_void_p), ("data", ctypes.c_uint8 * GID_BYTES)]


class _MessageInfo(ctypes.Structure):
    _fields_ = [("source_timestamp", ctypes.c_int64), ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64), ("reception_sequence_number", ctypes.c_uint64),
                ("publisher_gid", _Gid), ("from_intra_process", ctypes.c_bool)]


_GID_OFFSET = _MessageInfo.publisher_gid.offset + _Gid.data.offset
_LIBS: dict[str, object] = {}


def _libs():
    """(rcl, rcutils, libc) of the running ROS (the venv's ``lib``, else the loader's path)."""
    if not _LIBS:
        def load(name: str):
            local = os.path.join(sys.prefix, "lib", f"lib{name}.so")
            return ctypes.CDLL(local if os.path.exists(local) else f"lib{name}.so")

        rcl, rcutils = load("rcl"), load("rcutils")
        libc = ctypes.CDLL(ctypes.util.find_library("c"))
        rcl.rcl_take_serialized_message.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Bytes),
                                                    ctypes.POINTER(_MessageInfo), ctypes.c_void_p]
        rcl.rcl_take_serialized_message.restype = ctypes.c_int
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        rcutils.rcutils_uint8_array_init.argtypes = [ctypes.POINTER(_Bytes), ctypes.c_size_t,
                                                     ctypes.POINTER(_Allocator)]
        rcutils.rcutils_uint8_array_init.restype = ctypes.c_int
        rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_Bytes)]
        rcutils.rcutils_uint8_array_fini.restype = ctypes.c_int
        libc.memcmp.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t]
        libc.memcmp.restype = ctypes.c_int
        _LIBS.update(rcl=rcl, rcutils=rcutils, libc=libc)
    return _LIBS["rcl"], _LIBS["rcutils"], _LIBS["libc"]


class GidReader(Waitable):
    """The messages of ``subscription`` (a raw rclpy subscription just made by ``node``, which this
    takes off the node's list of subscriptions) handed to ``handler(data, gid)``: the CDR bytes and
    the publisher's 16-byte gid. The gid is the same ``bytes`` object while the publisher is."""

    def __init__(self, node, subscription, handler: Callable[[bytes, bytes], None]) -> None:
        super().__init__(node.default_callback_group)
        unlisted(node, subscription)  # no executor takes its messages
        self.node, self.sub, self.handler = node, subscription, handler
        self.msg_type, self.raw = subscription.msg_type, True  # (the form take_waiting reads)
        self.rcl, rcutils, self.libc = _libs()
        self.buffer = _Bytes()
        allocator = rcutils.rcutils_get_default_allocator()
        if rcutils.rcutils_uint8_array_init(ctypes.byref(self.buffer), INITIAL_CAPACITY, ctypes.byref(allocator)):
            raise MemoryError("rcutils_uint8_array_init failed")
        self.info = _MessageInfo()
        self.gid_at = ctypes.addressof(self.info) + _GID_OFFSET
        self.last = (ctypes.c_uint8 * GID_BYTES)()  # the gid of the message before, in place
        self.last_gid = b""
        self.args = (subscription.handle.pointer, ctypes.byref(self.buffer), ctypes.byref(self.info), None)
        self.index = 0
        self.destroyed = False
        node.add_waitable(self)
        if not hasattr(node, "polled"):
            node.polled = []
        node.polled.append(self)

    # -- the form of a subscription that take_waiting reads: handle, take_message, callback --------

    @property
    def handle(self):
        return self

    def __enter__(self):
        self.sub.handle.__enter__()
        return self

    def __exit__(self, *exc):
        return self.sub.handle.__exit__(*exc)

    def take_message(self, _msg_type=None, _raw=True):
        """``((data, gid), None)`` of the next waiting message, or None (hold ``handle``)."""
        if self.destroyed or self.rcl.rcl_take_serialized_message(*self.args) != RCL_RET_OK:
            return None
        data = ctypes.string_at(self.buffer.buffer, self.buffer.buffer_length)
        last = ctypes.addressof(self.last)
        if not self.last_gid or self.libc.memcmp(self.gid_at, last, GID_BYTES):
            ctypes.memmove(last, self.gid_at, GID_BYTES)
            self.last_gid = bytes(self.last)
        return (data, self.last_gid), None

    def callback(self, item) -> None:
        self.handler(*item)

    def take_all(self) -> None:
        """Hand every waiting message to the handler."""
        while True:
            with self.sub.handle:
                taken = self.take_message()
            if taken is None:
                return
            self.handler(*taken[0])

    def destroy(self) -> None:
        """End the subscription and free the buffer (the node's close: it is on ``polled``)."""
        if self.destroyed:
            return
        self.destroyed = True
        self.sub.destroy()
        _libs()[1].rcutils_uint8_array_fini(ctypes.byref(self.buffer))

    # -- Waitable -------------------------------------------------------------------------------

    def get_num_entities(self) -> NumberOfEntities:
        return NumberOfEntities(1, 0, 0, 0, 0, 0)

    def add_to_wait_set(self, wait_set) -> None:
        self.index = wait_set.add_subscription(self.sub.handle)

    def is_ready(self, wait_set) -> bool:
        return wait_set.is_ready("subscription", self.index)

    def take_data(self):
        self.take_all()  # the work is done here; execute has nothing left to do
        return None

    async def execute(self, taken_data) -> None:
        return None
