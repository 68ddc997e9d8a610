# The ADS symbols of the JLO's PLC (the template's GVL, jlo_hw/plc/GVL_JLO.st) and what they hold.
# physical (SI) = sign * scale * PLC value for the state; PLC value = physical / (sign * scale) for the
# command. Map your own PLC project here: its symbol names, types (LREAL, REAL, DINT, UDINT, INT,
# UINT, SINT, USINT, BOOL), scales and signs. Equal to jlo_hw.symbol_map's defaults (tested).
state:
  cycle:          {symbol: GVL_JLO.stState.nCycle,         type: UDINT, scale: 1.0, sign: 1, unit: "1"}
  motor_position: {symbol: GVL_JLO.stState.fMotorPosition, type: LREAL, scale: 1.0, sign: 1, unit: rad}
  motor_velocity: {symbol: GVL_JLO.stState.fMotorVelocity, type: LREAL, scale: 1.0, sign: 1, unit: rad/s}
  ankle_position: {symbol: GVL_JLO.stState.fAnklePosition, type: LREAL, scale: 1.0, sign: 1, unit: rad}
  ankle_velocity: {symbol: GVL_JLO.stState.fAnkleVelocity, type: LREAL, scale: 1.0, sign: 1, unit: rad/s}
  motor_torque:   {symbol: GVL_JLO.stState.fMotorTorque,   type: LREAL, scale: 1.0, sign: 1, unit: N m}
  spring_torque:  {symbol: GVL_JLO.stState.fSpringTorque,  type: LREAL, scale: 1.0, sign: 1, unit: N m}
  enabled:        {symbol: GVL_JLO.stState.bEnabled,       type: BOOL,  scale: 1.0, sign: 1, unit: ""}
  fault:          {symbol: GVL_JLO.stState.bFault,         type: BOOL,  scale: 1.0, sign: 1, unit: ""}
  fault_code:     {symbol: GVL_JLO.stState.nFaultCode,     type: UDINT, scale: 1.0, sign: 1, unit: ""}
  quick_stop:     {symbol: GVL_JLO.stState.bQuickStop,     type: BOOL,  scale: 1.0, sign: 1, unit: ""}
  setpoint:       {symbol: GVL_JLO.stState.fSetpoint,      type: LREAL, scale: 1.0, sign: 1, unit: rad/s}
  setpoint_cycle: {symbol: GVL_JLO.stState.nSetpointCycle, type: UDINT, scale: 1.0, sign: 1, unit: "1"}
command:
  motor_velocity: {symbol: GVL_JLO.stCommand.fMotorVelocity, type: LREAL, scale: 1.0, sign: 1, unit: rad/s}
  heartbeat:      {symbol: GVL_JLO.stCommand.nHeartbeat,     type: UDINT, scale: 1.0, sign: 1, unit: "1"}
  enable:         {symbol: GVL_JLO.stCommand.bEnable,        type: BOOL,  scale: 1.0, sign: 1, unit: ""}
  reset_fault:    {symbol: GVL_JLO.stCommand.bResetFault,    type: BOOL,  scale: 1.0, sign: 1, unit: ""}
