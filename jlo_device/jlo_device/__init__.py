"""The device shell shared by every node that is the plant on the graph: the simulated plant
(``jlo_sim``) and the ADS bridge to a TwinCAT PLC (``jlo_hw``). ``drive`` is the pure drive
supervision core (no rclpy); ``shell.DeviceNode`` the ROS side (see there)."""
