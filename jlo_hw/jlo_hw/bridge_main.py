"""``ros2 run jlo_hw ads_bridge [--ros-args --params-file FILE -p name:=value ...]``.

Start-up errors are one line on stderr and exit code 2, never a traceback: an invalid parameter,
a bad symbol map, an unreachable PLC, a wrong AMS Net ID or port, a PLC not in RUN, a symbol
missing or of the wrong type. SIGINT/SIGTERM stop it cleanly; on the way out it writes zero with
the drive disabled. The start-up is the simulated plant's (:func:`jlo_device.startup.run_device`).
"""

from __future__ import annotations

from typing import Any

from jlo_msgs_py import termination

USAGE = ("usage: ros2 run jlo_hw ads_bridge [--ros-args --params-file FILE] [-p NAME:=VALUE ...]\n"
         "  parameters: ads.* (ams_net_id, ip_address, tcp_port, ams_port, symbol_map_file, ...), node.*, "
         "limits.*, drive.* (docs/hardware.md)")


@termination.entry_point(termination.STOPPED)
def main(argv: list[str] | None = None) -> int:
    from jlo_device.startup import run_device

    from .ads_link import LinkError

    def make_node() -> object:
        from .bridge_node import AdsBridgeNode

        return AdsBridgeNode()

    return run_device("ads_bridge", USAGE, argv, make_node, _run, expected=(LinkError,))


def _run(node: Any, executor: Any) -> None:
    from jlo_msgs_py import cpu_latency

    # The plant's PM QoS request (docs/plant_node.md): no cycle of the loop waits for an idle CPU
    # to wake, here where the cycle is the real motor's.
    with cpu_latency.held(node.node_params.cpu_wakeup_latency_us, node.get_logger().info):
        node.spin_realtime(executor, until=termination.stopping)  # destroy_node then writes zero, drive disabled


if __name__ == "__main__":
    raise SystemExit(main())
