"""``identify`` as a ROS node: ``ros2 run jlo_ident identify --ros-args -p bag:=BAG ...``.

Parameters: ``bag`` (string, or a list of strings), ``experiment`` (motor | stiffness | load |
friction | all, default all), ``output_dir`` (default ``identification``), ``base_params`` (a
plant params file, default: none = the defaults), ``validate`` (default true), ``report``
(default true). The node runs the identification once (the same function as the CLI), logs the
results and exits: 0 on success, 2 on a user error (logged in one line). Reading a long bag is
logged every 25 % (the node's form of the CLI's progress bar).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from jlo_msgs_py import termination

NODE_NAME = "identify"


def main(argv: Sequence[str] | None = None) -> int:
    import rclpy
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import ParameterException

    from .errors import IdentError
    from .identify import EXPERIMENT_CHOICES
    from .identify_main import run

    args = list(sys.argv if argv is None else argv)
    try:
        termination.init_rclpy(args)
    except Exception as exc:
        print(f"identify: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    node = None
    try:
        from rclpy.node import Node

        node = Node(NODE_NAME, automatically_declare_parameters_from_overrides=False)
        log = node.get_logger()
        try:
            bag = node.declare_parameter("bag", "", ParameterDescriptor(
                description="bag directory or .mcap (string or list of strings)", dynamic_typing=True)).value
            experiment = node.declare_parameter("experiment", "all").value
            output = node.declare_parameter("output_dir", "identification").value
            base = node.declare_parameter("base_params", "").value
            validate = node.declare_parameter("validate", True).value
            report = node.declare_parameter("report", True).value
        except ParameterException as exc:
            log.error(f"bad parameter: {exc}")
            return 2
        bags = [bag] if isinstance(bag, str) else [str(b) for b in (bag or [])]
        bags = [b for b in bags if b]
        if not bags:
            log.error("parameter 'bag' is empty: give the bag to identify (-p bag:=DIR)")
            return 2
        if experiment not in EXPERIMENT_CHOICES:
            log.error(f"parameter 'experiment' = {experiment!r} is not one of {', '.join(EXPERIMENT_CHOICES)}")
            return 2
        from jlo_msgs_py.atomic import OutputPathError, check_output_dir

        try:  # before any bag is read or fit started
            check_output_dir(str(output), "output_dir")
        except OutputPathError as exc:
            log.error(str(exc))
            return 2
        from .progress import LogProgress

        try:
            outcome = run(bags, str(experiment), Path(str(output)), base_params=str(base) or None,
                          validate=bool(validate), report=bool(report), log=log.info,
                          progress=LogProgress(log.info))
        except IdentError as exc:
            log.error(str(exc).splitlines()[0])
            return 2
        for er in outcome.results:
            if er.ok:
                for r in er.results:
                    log.info(f"{r.name}: {'ok' if r.success else 'FAILED'} {r.params}")
        for f in outcome.files:
            log.info(f"wrote {f}")
        if outcome.failures:
            log.error("; ".join(outcome.failures))
            return 2
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
