"""The subset of the ROS 2 XML launch format that the jlo launch files use, as a pure parser.

``parse(path, arguments)`` reads a ``*.launch.xml`` file and returns the processes it describes
(:class:`NodeSpec`, in file order) after evaluating every argument, substitution, group and
include; nothing is started (:mod:`.runner` does that). It never imports rclpy.

Supported (the same meaning as in ros2/launch and launch_ros; anything else is an error naming
the file and line):

* ``<launch>`` (the root), ``<arg name default description>`` (a launch argument: the value given
  on the command line or by an include, else ``default``; no default and not given = error) with
  optional ``<choice value>`` children (the value must be one of them, else an error, as
  launch's ``choices``), ``<let name value>`` (set a launch configuration),
* ``<node pkg exec name namespace args output on_exit>`` with ``<param name value>``,
  ``<param from="FILE"/>`` and ``<remap from to>`` children; ``on_exit="shutdown"`` (the only value
  launch's XML takes) makes the node required: when it exits, the launch stops (:mod:`.runner`),
* ``<group scoped>`` (launch configurations set inside stay inside unless ``scoped="false"``)
  with ``<push-ros-namespace namespace>`` (relative namespaces stack: ``left`` inside ``/outer``
  is ``/outer/left``; an empty one is a no-op),
* ``<include file>`` with ``<arg name value>`` children (the included file sees the includer's
  configurations plus these; it is scoped, as if it were in a group),
* ``if`` / ``unless`` on ``<let>``, ``<node>``, ``<group>`` and ``<include>`` (the action is taken
  only when the condition is ``true``/``1`` (``if``) or ``false``/``0`` (``unless``); anything else is
  an error, as ``launch``'s condition expressions),
* substitutions ``$(var NAME)``, ``$(find-pkg-share PKG)`` and ``$(equals A B)`` /
  ``$(not-equals A B)`` (``true`` or ``false``), nestable, in any attribute.

Assumption (the launch format leaves it to launch_ros): ``<param name value>`` becomes
``-p name:=value`` and ``<param from>`` ``--params-file FILE``, in the order they are written;
a params file's keys must match the node's fully qualified name (``/**/plant:`` or
``/left/plant:``; a bare ``plant:`` only matches ``/plant``), as with the real launch.
"""

from __future__ import annotations

import shlex
import xml.parsers.expat
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..topics import normalize_namespace


class LaunchError(Exception):
    """A bad launch file or argument; ``str()`` is the one line to print (file:line: what)."""


@dataclass
class Element:
    """An XML element with the line it starts on."""

    tag: str
    attrs: dict[str, str]
    line: int
    children: list[Element] = field(default_factory=list)


@dataclass(frozen=True)
class NodeSpec:
    """One process to start: ``ros2 run pkg exec args... --ros-args ros_args...``."""

    pkg: str
    exec: str
    name: str | None  # __node remap (None: the executable's own node name)
    namespace: str  # absolute, '/' = none
    args: tuple[str, ...]
    ros_args: tuple[str, ...]  # -r / -p / --params-file, in file order
    source: str  # "file:line" of the <node>
    required: bool = False  # on_exit="shutdown": its exit ends the launch

    @property
    def label(self) -> str:
        """The prefix of the process's output: its fully qualified node name without the
        leading '/' (``left/plant``), or the executable's name when the node is not named."""
        base = self.name or self.exec
        return base if self.namespace == "/" else f"{self.namespace.strip('/')}/{base}"

    @property
    def full_name(self) -> str:
        base = self.name or self.exec
        return ("" if self.namespace == "/" else self.namespace) + "/" + base


@dataclass(frozen=True)
class ArgSpec:
    name: str
    default: str | None
    description: str
    choices: tuple[str, ...] = ()  # <choice value> children; () = any value


# Allowed attributes per tag (and which are required).
_TAGS: dict[str, tuple[set[str], set[str]]] = {
    "launch": (set(), set()),
    "arg": ({"name", "default", "description", "value"}, {"name"}),  # value: only inside <include>
    "let": ({"name", "value", "if", "unless"}, {"name", "value"}),
    "choice": ({"value"}, {"value"}),
    "node": ({"pkg", "exec", "name", "namespace", "args", "output", "on_exit", "if", "unless"}, {"pkg", "exec"}),
    "param": ({"name", "value", "from"}, set()),
    "remap": ({"from", "to"}, {"from", "to"}),
    "group": ({"scoped", "if", "unless"}, set()),
    "push-ros-namespace": ({"namespace"}, {"namespace"}),
    "include": ({"file", "if", "unless"}, {"file"}),
}
# Where each tag may appear.
_PARENTS = {
    "param": {"node"}, "remap": {"node"}, "push-ros-namespace": {"group", "launch"},
    "arg": {"launch", "group", "include"}, "choice": {"arg"},
}
_ACTIONS = {"arg", "let", "node", "group", "push-ros-namespace", "include"}


def read_xml(path: Path) -> Element:
    """Parse ``path`` into :class:`Element` s with line numbers (expat keeps them, ElementTree
    does not); every error is a LaunchError naming the file and line."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LaunchError(f"{path}: cannot read the launch file: {exc.strerror or exc}") from None
    parser = xml.parsers.expat.ParserCreate()
    stack: list[Element] = []
    root: list[Element] = []

    def start(tag: str, attrs: dict[str, str]) -> None:
        el = Element(tag, dict(attrs), parser.CurrentLineNumber)
        if stack:
            stack[-1].children.append(el)
        else:
            root.append(el)
        stack.append(el)

    def end(_tag: str) -> None:
        stack.pop()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as exc:
        raise LaunchError(f"{path}:{exc.lineno}: not well-formed XML: "
                          f"{xml.parsers.expat.ErrorString(exc.code)}") from None
    if root[0].tag != "launch":
        raise LaunchError(f"{path}:{root[0].line}: the root element must be <launch>, not <{root[0].tag}>")
    return root[0]


def _check(path: Path, el: Element, parent: str) -> None:
    where = f"{path}:{el.line}"
    if el.tag not in _TAGS:
        raise LaunchError(f"{where}: unknown tag <{el.tag}> (this front reads: "
                          f"{', '.join(sorted(_TAGS))})")
    allowed, required = _TAGS[el.tag]
    for a in el.attrs:
        if a not in allowed:
            raise LaunchError(f"{where}: unknown attribute '{a}' of <{el.tag}> (allowed: "
                              f"{', '.join(sorted(allowed)) or 'none'})")
    for a in sorted(required - set(el.attrs)):
        raise LaunchError(f"{where}: <{el.tag}> needs the attribute '{a}'")
    parents = _PARENTS.get(el.tag)
    if parents is not None and parent not in parents:
        raise LaunchError(f"{where}: <{el.tag}> cannot be inside <{parent}>")
    if parents is None and el.tag in _ACTIONS and parent not in ("launch", "group"):
        raise LaunchError(f"{where}: <{el.tag}> cannot be inside <{parent}>")
    if el.tag == "launch" and parent != "":
        raise LaunchError(f"{where}: <launch> can only be the root element")
    if el.tag == "arg" and (parent == "include") != ("value" in el.attrs):
        raise LaunchError(f"{where}: <arg> takes 'value' inside <include> (name value) and only there "
                          "(elsewhere: name default description)")
    if el.tag == "arg" and parent == "include" and (set(el.attrs) - {"name", "value"} or el.children):
        raise LaunchError(f"{where}: <arg> inside <include> takes only name and value")
    if el.tag == "node" and el.attrs.get("on_exit", "shutdown") != "shutdown":
        raise LaunchError(f"{where}: on_exit={el.attrs['on_exit']!r}: launch's XML takes only on_exit=\"shutdown\"")
    if el.tag == "param":
        has_value, has_from = "value" in el.attrs, "from" in el.attrs
        if has_from == ("name" in el.attrs or has_value) or ("name" in el.attrs) != has_value:
            raise LaunchError(f"{where}: <param> takes either name and value, or from")
    for child in el.children:
        _check(path, child, el.tag)


# ---- substitutions ---------------------------------------------------------------------------
def substitute(text: str, config: Mapping[str, str], find_share: Callable[[str], str], where: str) -> str:
    """Evaluate ``$(var NAME)`` / ``$(find-pkg-share PKG)`` (nestable) in ``text``."""
    out, i = [], 0
    while i < len(text):
        if text.startswith("$(", i):
            inner, i = _closing(text, i + 2, where)
            out.append(_evaluate(substitute(inner, config, find_share, where), config, find_share, where))
        else:
            out.append(text[i])
            i += 1
    return "".join(out)


def _closing(text: str, start: int, where: str) -> tuple[str, int]:
    depth, i = 1, start
    while i < len(text):
        if text.startswith("$(", i):
            depth += 1
            i += 2
            continue
        if text[i] == ")":
            depth -= 1
            if depth == 0:
                return text[start:i], i + 1
        i += 1
    raise LaunchError(f"{where}: unterminated substitution in {text!r}")


def _evaluate(expr: str, config: Mapping[str, str], find_share: Callable[[str], str], where: str) -> str:
    try:
        parts = shlex.split(expr)
    except ValueError as exc:
        raise LaunchError(f"{where}: bad substitution $({expr}): {exc}") from None
    if not parts:
        raise LaunchError(f"{where}: empty substitution $()")
    kind, args = parts[0], parts[1:]
    if kind == "var":
        if len(args) != 1:
            raise LaunchError(f"{where}: $(var NAME) takes one name, got $({expr})")
        if args[0] not in config:
            raise LaunchError(f"{where}: launch configuration '{args[0]}' is not set (no <arg>/<let> of that "
                              "name before this point)")
        return config[args[0]]
    if kind == "find-pkg-share":
        if len(args) != 1:
            raise LaunchError(f"{where}: $(find-pkg-share PKG) takes one package, got $({expr})")
        try:
            return find_share(args[0])
        except LookupError as exc:
            raise LaunchError(f"{where}: $(find-pkg-share {args[0]}): {exc}") from None
    if kind in ("equals", "not-equals"):
        if len(args) != 2:
            raise LaunchError(f"{where}: $({kind} A B) takes two values, got $({expr})")
        return "true" if (args[0] == args[1]) == (kind == "equals") else "false"
    raise LaunchError(f"{where}: unknown substitution $({kind} ...) (this front knows var, find-pkg-share, "
                      "equals, not-equals)")


def condition(value: str, attr: str, where: str) -> bool:
    """``launch``'s condition expression: true/1 or false/0 (any case), else an error."""
    v = value.strip().lower()
    if v in ("true", "1"):
        return True
    if v in ("false", "0"):
        return False
    raise LaunchError(f"{where}: {attr}={value!r} must be true, false, 1 or 0")


# ---- evaluation ------------------------------------------------------------------------------
def push_namespace(current: str, pushed: str) -> str:
    """launch_ros's rule: an absolute namespace replaces, a relative one is appended, '' is a no-op."""
    pushed = pushed.strip()
    if not pushed:
        return current
    if pushed.startswith("/"):
        return normalize_namespace(pushed)
    return normalize_namespace(current.rstrip("/") + "/" + pushed)


@dataclass
class _Scope:
    config: dict[str, str]
    namespace: str


class _Evaluator:
    def __init__(self, find_share: Callable[[str], str]) -> None:
        self.find_share = find_share
        self.nodes: list[NodeSpec] = []
        self.declared: list[ArgSpec] = []
        self.files: list[Path] = []

    def run_file(self, path: Path, scope: _Scope, depth: int = 0) -> None:
        if depth > 20:
            raise LaunchError(f"{path}: includes nest more than 20 deep (an include cycle?)")
        root = read_xml(path)
        _check(path, root, "")
        self.files.append(path)
        self.actions(path, root.children, scope, depth, top=depth == 0)

    def actions(self, path: Path, elements: list[Element], scope: _Scope, depth: int, top: bool = False) -> None:
        for el in elements:
            where = f"{path}:{el.line}"

            def sub(name: str, el: Element = el, where: str = where) -> str:
                return substitute(el.attrs[name], scope.config, self.find_share, where)

            if "if" in el.attrs and not condition(sub("if"), "if", where):
                continue
            if "unless" in el.attrs and condition(sub("unless"), "unless", where):
                continue
            if el.tag == "arg":
                default = sub("default") if "default" in el.attrs else None
                choices = tuple(c.attrs["value"] for c in el.children)  # literal, as launch's
                if top:
                    self.declared.append(ArgSpec(el.attrs["name"], el.attrs.get("default"),
                                                 el.attrs.get("description", ""), choices))
                if el.attrs["name"] not in scope.config:
                    if default is None:
                        raise LaunchError(f"{where}: required launch argument '{el.attrs['name']}' was not given "
                                          f"(pass {el.attrs['name']}:=VALUE)")
                    scope.config[el.attrs["name"]] = default
                value = scope.config[el.attrs["name"]]
                if choices and value not in choices:  # launch's wording
                    raise LaunchError(f"{where}: Argument \"{el.attrs['name']}\" provided value \"{value}\" is not "
                                      f"valid. Valid options are: {list(choices)}")
            elif el.tag == "let":
                scope.config[el.attrs["name"]] = sub("value")
            elif el.tag == "push-ros-namespace":
                scope.namespace = push_namespace(scope.namespace, sub("namespace"))
            elif el.tag == "group":
                scoped = el.attrs.get("scoped", "true").strip().lower()
                if scoped not in ("true", "false"):
                    raise LaunchError(f"{where}: <group scoped> must be true or false, got {el.attrs['scoped']!r}")
                if scoped == "true":
                    self.actions(path, el.children, _Scope(dict(scope.config), scope.namespace), depth)
                else:  # configurations leak out; the namespace push stays in the group
                    inner = _Scope(scope.config, scope.namespace)
                    self.actions(path, el.children, inner, depth)
            elif el.tag == "include":
                target = Path(sub("file"))
                if not target.is_absolute():
                    target = (path.parent / target).resolve()
                if not target.is_file():
                    raise LaunchError(f"{where}: included file {target} does not exist")
                inner = _Scope(dict(scope.config), scope.namespace)
                for a in el.children:
                    if a.tag != "arg":
                        raise LaunchError(f"{path}:{a.line}: <include> takes only <arg name value> children")
                    inner.config[a.attrs["name"]] = substitute(a.attrs["value"], scope.config, self.find_share,
                                                               f"{path}:{a.line}")
                self.run_file(target, inner, depth + 1)
            elif el.tag == "node":
                self.nodes.append(self.node(path, el, scope, where))

    def node(self, path: Path, el: Element, scope: _Scope, where: str) -> NodeSpec:
        def sub(text: str, w: str = where) -> str:
            return substitute(text, scope.config, self.find_share, w)

        ns = scope.namespace
        if "namespace" in el.attrs:
            ns = push_namespace(ns, sub(el.attrs["namespace"]))
        name = sub(el.attrs["name"]) if "name" in el.attrs else None
        if name is not None and (not name or "/" in name):
            raise LaunchError(f"{where}: node name {name!r} must be a plain name (set namespaces with namespace=)")
        ros_args: list[str] = []
        if name:
            ros_args += ["-r", f"__node:={name}"]
        if ns != "/":
            ros_args += ["-r", f"__ns:={ns}"]
        for c in el.children:
            w = f"{path}:{c.line}"
            if c.tag == "param":
                if "from" in c.attrs:
                    f = Path(sub(c.attrs["from"], w))
                    f = f if f.is_absolute() else (path.parent / f).resolve()
                    if not f.is_file():
                        raise LaunchError(f"{w}: params file {f} does not exist")
                    ros_args += ["--params-file", str(f)]
                else:
                    ros_args += ["-p", f"{sub(c.attrs['name'], w)}:={sub(c.attrs['value'], w)}"]
            elif c.tag == "remap":
                ros_args += ["-r", f"{sub(c.attrs['from'], w)}:={sub(c.attrs['to'], w)}"]
        try:
            args = tuple(shlex.split(sub(el.attrs["args"]))) if "args" in el.attrs else ()
        except ValueError as exc:
            raise LaunchError(f"{where}: bad args: {exc}") from None
        return NodeSpec(sub(el.attrs["pkg"]), sub(el.attrs["exec"]), name, ns, args, tuple(ros_args), where,
                        required="on_exit" in el.attrs)


@dataclass(frozen=True)
class LaunchPlan:
    nodes: tuple[NodeSpec, ...]
    arguments: tuple[ArgSpec, ...]  # declared by the top file
    files: tuple[Path, ...]  # every file read, includes too


def parse(path: Path | str, arguments: Mapping[str, str] | None = None,
          find_share: Callable[[str], str] | None = None) -> LaunchPlan:
    """Evaluate a launch file (see the module docstring). ``find_share(pkg)`` returns a package's
    share directory (raises LookupError for an unknown package); default: the ament index."""
    ev = _Evaluator(find_share or default_find_share)
    ev.run_file(Path(path), _Scope(dict(arguments or {}), "/"))
    names = [n.full_name for n in ev.nodes]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise LaunchError(f"{path}: two processes would have the node name {dup[0]}")
    return LaunchPlan(tuple(ev.nodes), tuple(ev.declared), tuple(ev.files))


def default_find_share(pkg: str) -> str:
    from ..cli import ament
    from ..cli.common import CliError

    try:
        return str(ament.package_prefix(pkg) / "share" / pkg)
    except CliError as exc:
        raise LookupError(str(exc)) from None


def parse_launch_arguments(items: list[str]) -> dict[str, str]:
    """``["namespace:=/left", "controller:=pd_star"]`` -> a dict (ros2launch's syntax)."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition(":=")
        if not sep or not name:
            raise LaunchError(f"launch argument {item!r} is not of the form NAME:=VALUE")
        out[name] = value
    return out


__all__ = ["ArgSpec", "LaunchError", "LaunchPlan", "NodeSpec", "parse", "parse_launch_arguments",
           "push_namespace", "substitute"]
