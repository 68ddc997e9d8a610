"""The bridge's capabilities beyond topics: services, parameters, connection graph, time.

* **services**: every service in the bridge's namespace (and below) whose ``.srv`` is installed is
  advertised with request/response encoding ``cdr`` and ``ros2msg`` schemas
  (``std_srvs/srv/Trigger_Request`` ...): ``jlo/drive/enable``, ``jlo/drive/reset_fault``, the
  nodes' parameter and lifecycle services, and so the manager's switch (its ``set_parameters``
  with ``active_controller``). A call is deserialized into the request type (a malformed payload
  is refused with an error naming the type), forwarded with an rclpy client and the response
  serialized back; no answer within ``service_timeout_s`` is an error.
* **parameters**: the names are ``<node>.<parameter>`` (``/plant.node.mode``), as in
  foxglove_bridge. Get goes to the nodes' ``get_parameters`` (all of a node's with
  ``list_parameters`` when no name is given); set to ``set_parameters`` with each value converted
  to the type the parameter has (an integer for a double parameter is sent as a double). A value
  the node refuses (range, read-only, its own validation) is reported back: the reply carries the
  value the node still has, and a status message of level error says who refused what and why.
* **connectionGraph**: publishers and subscribers of every served topic and the providers of every
  served service, by node, re-published when it changes while a client wants it.
* **time** (only with ``use_sim_time``): the bridge's ROS clock, driven by /clock, at most every
  ``time_period_s`` of wall time.

The server calls these from its own threads; ROS entities are created in the executor thread
(:meth:`FoxgloveBridge.call_soon`), and a call waits on its future there, never in the executor.
"""

from __future__ import annotations

import functools
import threading
from typing import TYPE_CHECKING, Any

import foxglove
from foxglove import MessageSchema, Parameter, ParameterType, Schema, Service, ServiceSchema, StatusLevel

from ..cli.common import CliError, get_type
from . import msgdefs
from .params import BridgeParams

if TYPE_CHECKING:
    from .bridge import FoxgloveBridge

_PARAM_SERVICES = ("get_parameters", "set_parameters", "list_parameters")


class Capabilities:
    def __init__(self, bridge: FoxgloveBridge, params: BridgeParams) -> None:
        self.b = bridge
        self.p = params
        self.server: Any = None
        self._services: dict[str, str] = {}  # advertised name -> type
        self._skipped: set[str] = set()
        self._clients: dict[str, Any] = {}
        self._lock = threading.Lock()
        self.graph_wanted = False
        self._graph_sig: Any = None
        self._last_time = -1

    def attach(self, server: Any) -> None:
        self.server = server

    # ---- calling a ROS service from a server thread ----------------------------------------
    def call(self, name: str, srv_cls: Any, request: Any) -> Any:
        t = self.p.service_timeout_s
        client = self._client(name, srv_cls)
        if not client.wait_for_service(timeout_sec=t):
            raise TimeoutError(f"service {name} is not available")
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(t):
            client.remove_pending_request(future)
            raise TimeoutError(f"no answer from {name} within {t:g} s")
        return future.result()

    def _client(self, name: str, srv_cls: Any) -> Any:
        with self._lock:
            c = self._clients.get(name)
        if c is not None and c.srv_type is srv_cls:
            return c
        made = threading.Event()
        box: list[Any] = []

        def make() -> None:
            box.append(self.b.create_client(srv_cls, name))
            made.set()

        self.b.call_soon(make)
        if not made.wait(self.p.service_timeout_s):
            raise TimeoutError("the bridge's executor did not create the client in time")
        with self._lock:
            self._clients[name] = box[0]
        return box[0]

    # ---- services ---------------------------------------------------------------------------
    def refresh(self) -> None:
        """Executor thread, each discovery: advertise new services, remove gone ones, graph."""
        if self.server is None:
            return
        found = {}
        for name, types in self.b.get_service_names_and_types():
            if self.b.in_scope(name) and len(types) == 1 and name not in self._skipped:
                found[name] = types[0]
        gone = [n for n, t in self._services.items() if found.get(n) != t]
        if gone:
            self.server.remove_services(gone)
            for n in gone:
                del self._services[n]
        new = []
        for name, srvtype in found.items():
            if name in self._services:
                continue
            try:
                new.append(self._service(name, srvtype))
            except (msgdefs.DefinitionError, CliError) as exc:
                self._skipped.add(name)
                self.b.get_logger().warning(f"not serving service {name}: {exc}")
                continue
            self._services[name] = srvtype
        if new:
            self.server.add_services(new)
        self.publish_graph()

    def _service(self, name: str, srvtype: str) -> Any:
        req, res = msgdefs.service_definitions(srvtype)
        cls = get_type(srvtype, "srv")
        schema = ServiceSchema(
            srvtype,
            request=MessageSchema(encoding="cdr", schema=Schema(name=f"{srvtype}_Request", encoding="ros2msg",
                                                                data=req.encode())),
            response=MessageSchema(encoding="cdr", schema=Schema(name=f"{srvtype}_Response", encoding="ros2msg",
                                                                 data=res.encode())))
        return Service(name, schema=schema, handler=functools.partial(self._call_service, name, srvtype, cls))

    def _call_service(self, name: str, srvtype: str, cls: Any, request: Any) -> bytes:
        from rclpy.serialization import deserialize_message, serialize_message

        try:
            req = deserialize_message(bytes(request.payload), cls.Request)
        except Exception as exc:  # noqa: BLE001 - rmw's error for bytes that are no CDR of this type
            raise ValueError(f"the request is not a CDR-encoded {srvtype}_Request "
                             f"({len(request.payload)} bytes): {str(exc).splitlines()[0]}") from None
        return bytes(serialize_message(self.call(name, cls, req)))

    # ---- parameters -------------------------------------------------------------------------
    def _param_nodes(self) -> list[str]:
        services = {n for n, _t in self.b.get_service_names_and_types()}
        out = []
        for name, ns in self.b.get_node_names_and_namespaces():
            fqn = (ns.rstrip("/") + "/" + name) if ns != "/" else "/" + name
            if self.b.in_scope(fqn) and all(f"{fqn}/{s}" in services for s in _PARAM_SERVICES):
                out.append(fqn)
        return sorted(set(out))

    def _get(self, fqn: str, names: list[str]) -> list[tuple[str, Any]]:
        from rcl_interfaces.srv import GetParameters

        res = self.call(f"{fqn}/get_parameters", GetParameters, GetParameters.Request(names=names))
        return list(zip(names, res.values, strict=True))

    def _list(self, fqn: str) -> list[str]:
        from rcl_interfaces.srv import ListParameters

        res = self.call(f"{fqn}/list_parameters", ListParameters, ListParameters.Request())
        return sorted(res.result.names)

    def get_parameters(self, names: list[str]) -> list[Any]:
        wanted: dict[str, list[str] | None] = {}
        if not names:
            wanted = dict.fromkeys(self._param_nodes())
        for full in names:
            fqn, _, pname = full.partition(".")
            lst = wanted.setdefault(fqn, [])
            if lst is not None and pname:
                lst.append(pname)
        out = []
        for fqn, pnames in wanted.items():
            try:
                pairs = self._get(fqn, pnames if pnames else self._list(fqn))
            except (TimeoutError, RuntimeError) as exc:
                self._status(f"parameters of {fqn}: {exc}", StatusLevel.Warning)
                continue
            for pname, value in pairs:
                fp = to_foxglove(f"{fqn}.{pname}", value)
                if fp is not None:
                    out.append(fp)
        return out

    def set_parameters(self, parameters: list[Any]) -> list[Any]:
        from rcl_interfaces.msg import Parameter as ParameterMsg
        from rcl_interfaces.srv import SetParameters

        by_node: dict[str, list[tuple[str, Any]]] = {}
        for fp in parameters:
            fqn, _, pname = fp.name.partition(".")
            by_node.setdefault(fqn, []).append((pname, fp.get_value()))
        out = []
        for fqn, items in by_node.items():
            try:
                current = dict(self._get(fqn, [n for n, _v in items]))
                msgs, refused = [], []
                for pname, value in items:
                    pv = to_ros(value, current[pname].type)
                    if pv is None:
                        refused.append(f"{pname} = {value!r}: no such parameter, or not of a type this value "
                                       "can be converted to")
                        continue
                    msgs.append(ParameterMsg(name=pname, value=pv))
                if msgs:
                    res = self.call(f"{fqn}/set_parameters", SetParameters, SetParameters.Request(parameters=msgs))
                    for m, r in zip(msgs, res.results, strict=True):
                        if not r.successful:
                            refused.append(f"{m.name} = {from_ros(m.value)!r}: {r.reason or 'refused'}")
                for why in refused:
                    self._status(f"{fqn} refused {why}", StatusLevel.Error)
                pairs = self._get(fqn, [n for n, _v in items])
            except (TimeoutError, RuntimeError) as exc:
                self._status(f"setting parameters of {fqn}: {exc}", StatusLevel.Error)
                continue
            for pname, value in pairs:
                fp = to_foxglove(f"{fqn}.{pname}", value)
                if fp is not None:
                    out.append(fp)
        return out

    def _status(self, message: str, level: Any) -> None:
        self.b.get_logger().warning(message)
        if self.server is not None:
            self.server.publish_status(message, level)

    # ---- connection graph (executor thread) -------------------------------------------------
    def publish_graph(self) -> None:
        if not self.graph_wanted or self.server is None:
            self._graph_sig = None
            return
        me = self.b.get_fully_qualified_name()

        def fqn(info: Any) -> str:
            ns = info.node_namespace
            return (ns.rstrip("/") + "/" + info.node_name) if ns != "/" else "/" + info.node_name

        sig: list[tuple[str, str, tuple[str, ...]]] = []
        for topic in sorted(self.b.topics):
            pubs = tuple(sorted({fqn(i) for i in self.b.get_publishers_info_by_topic(topic)} - {me}))
            subs = tuple(sorted({fqn(i) for i in self.b.get_subscriptions_info_by_topic(topic)} - {me}))
            sig += [("pub", topic, pubs), ("sub", topic, subs)]
        providers: dict[str, set[str]] = {}
        for name, ns in self.b.get_node_names_and_namespaces():
            node = (ns.rstrip("/") + "/" + name) if ns != "/" else "/" + name
            if node == me or not self.b.in_scope(node):
                continue
            try:
                for srv, _types in self.b.get_service_names_and_types_by_node(name, ns):
                    if srv in self._services:
                        providers.setdefault(srv, set()).add(node)
            except Exception:  # noqa: BLE001 - the node left the graph meanwhile
                continue
        sig += [("srv", s, tuple(sorted(p))) for s, p in sorted(providers.items())]
        if sig == self._graph_sig:
            return
        self._graph_sig = sig
        g = foxglove.ConnectionGraph()
        for kind, name, ids in sig:
            if kind == "pub":
                g.set_published_topic(name, list(ids))
            elif kind == "sub":
                g.set_subscribed_topic(name, list(ids))
            else:
                g.set_advertised_service(name, list(ids))
        self.server.publish_connection_graph(g)

    # ---- time (the bridge's pump thread) -----------------------------------------------------
    def broadcast_time(self, now_ns: int) -> None:
        """The stack's time to the clients, when it moved since the last one sent."""
        if now_ns != self._last_time and self.server is not None:
            self._last_time = now_ns
            self.server.broadcast_time(now_ns)


# ---- values between rcl_interfaces and foxglove ------------------------------------------------
def from_ros(pv: Any) -> Any:
    """An rcl_interfaces/ParameterValue as plain Python (None when not set)."""
    from rclpy.parameter import parameter_value_to_python

    if pv.type == 0:
        return None
    v = parameter_value_to_python(pv)
    if isinstance(v, (list, tuple)) or hasattr(v, "tolist"):
        return list(v)
    return v


def to_foxglove(name: str, pv: Any) -> Any:
    v = from_ros(pv)
    if v is None:
        return None
    if pv.type == 3:  # double: keep 1.0 a float on the wire
        return Parameter(name, value=float(v), type=ParameterType.Float64)
    if pv.type == 8:
        return Parameter(name, value=[float(x) for x in v], type=ParameterType.Float64Array)
    if pv.type == 5:
        return Parameter(name, value=bytes(v))
    return Parameter(name, value=v)


def to_ros(value: Any, ros_type: int) -> Any:
    """``value`` (from a client) as an rcl_interfaces/ParameterValue of ``ros_type`` (the type the
    parameter has now), or None when it does not convert (or the parameter is not set)."""
    from rcl_interfaces.msg import ParameterValue

    pv = ParameterValue(type=ros_type)
    try:
        if ros_type == 1 and isinstance(value, bool):
            pv.bool_value = value
        elif ros_type == 2 and isinstance(value, int) and not isinstance(value, bool):
            pv.integer_value = value
        elif ros_type == 3 and isinstance(value, (int, float)) and not isinstance(value, bool):
            pv.double_value = float(value)
        elif ros_type == 4 and isinstance(value, str):
            pv.string_value = value
        elif ros_type == 5 and isinstance(value, (bytes, bytearray)):
            pv.byte_array_value = [bytes([b]) for b in value]
        elif ros_type == 6 and isinstance(value, list) and all(isinstance(x, bool) for x in value):
            pv.bool_array_value = value
        elif ros_type == 7 and isinstance(value, list) and all(isinstance(x, int) and not isinstance(x, bool)
                                                              for x in value):
            pv.integer_array_value = value
        elif ros_type == 8 and isinstance(value, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                              for x in value):
            pv.double_array_value = [float(x) for x in value]
        elif ros_type == 9 and isinstance(value, list) and all(isinstance(x, str) for x in value):
            pv.string_array_value = value
        else:
            return None
    except (TypeError, ValueError, AssertionError):
        return None
    return pv
