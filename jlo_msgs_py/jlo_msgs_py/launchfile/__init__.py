"""``ros2 launch`` for machines without ros2launch: a pure parser of the XML launch format's subset
the jlo launch files use (:mod:`.parser`) and a thin process runner (:mod:`.runner`)."""
