"""Live view of the stack in Foxglove or Lichtblick: a WebSocket bridge on foxglove-sdk.

``ros2 run jlo_msgs_py foxglove_bridge`` (:mod:`.main`); the node is :mod:`.bridge`, the
services / parameters / connection-graph capabilities :mod:`.capabilities`, the schemas
:mod:`.msgdefs` (pure). docs/foxglove.md says how to connect and what is sent.
"""
