(* The drive supervision on the PLC side of the ADS contract (docs/hardware.md). Call once per PLC
   task cycle (1 ms), after the inputs are read and before the outputs are written:

       GVL_JLO.stState.nCycle := _TaskInfo[GETCURTASKINDEXEX()].CycleCount;
       GVL_JLO.stState.fSetpoint := fbDrive.fSetpoint;    (* the last cycle's: what the drive held *)
       GVL_JLO.stState.nSetpointCycle := nSetpointSince;  (* and since which cycle *)
       fbDrive(stCommand := GVL_JLO.stCommand, fMotorPosition := GVL_JLO.stState.fMotorPosition);
       IF fbDrive.fSetpoint <> GVL_JLO.stState.fSetpoint THEN
           nSetpointSince := GVL_JLO.stState.nCycle;      (* a UDINT of MAIN *)
       END_IF
       fVelocitySetpoint := fbDrive.fSetpoint;            (* to the drive (velocity mode) *)
       GVL_JLO.stState.bEnabled := fbDrive.bEnabled;     (* and bFault, nFaultCode, bQuickStop *)

   nCycle, fSetpoint and nSetpointCycle are the samples' time base: the bridge reads the PLC on its
   own clock (a cycle may be read twice or not at all); with them every cycle's setpoint is known,
   read or not, and the identification takes the samples one per PLC cycle with the setpoint the
   drive held (docs/hardware.md).

   Semantics (the same as jlo_hw.plc_logic.PlcDrive, which the emulator runs, and as the simulated
   plant's drive in realtime mode):
   1. bResetFault (rising edge) clears a fault; the drive comes back disabled.
   2. A non-finite velocity command faults (nFaultCode 2).
   3. The heartbeat advances when nHeartbeat differs from the previous cycle's (counted while
      enabled). nStallCycles cycles without an advance: quick stop, the setpoint ramps to 0 at
      fAccelerationLimit. nWatchdogCycles cycles without an advance: fault (nFaultCode 1).
   4. Enabled = bEnable AND NOT fault. Disabled or faulted: setpoint 0.
   5. Enabled with a live heartbeat: the command clamped to +-fVelocityLimit, and to 0 in the
      direction of a software endstop the motor is at or beyond. *)
FUNCTION_BLOCK FB_JloDrive
VAR_INPUT
    stCommand          : ST_JloCommand;
    fMotorPosition     : LREAL;            (* [rad] *)
    fCycleTime         : LREAL := 0.001;   (* PLC task cycle [s] *)
    nStallCycles       : UDINT := 3;       (* heartbeat stall -> quick stop *)
    nWatchdogCycles    : UDINT := 100;     (* heartbeat stall -> fault *)
    fVelocityLimit     : LREAL := 628.0;   (* [rad/s], 6000 rpm (Sec. 5.2) *)
    fAccelerationLimit : LREAL := 24678.0; (* [rad/s^2] (Sec. 3.2) *)
    fPositionMin       : LREAL := -40.0;   (* software endstops [rad] *)
    fPositionMax       : LREAL := 90.0;
END_VAR
VAR_OUTPUT
    fSetpoint  : LREAL;
    bEnabled   : BOOL;
    bFault     : BOOL;
    nFaultCode : UDINT;
    bQuickStop : BOOL;
END_VAR
VAR
    nLastHeartbeat : UDINT;
    nStalled       : UDINT;
    bLastReset     : BOOL;
    fStep          : LREAL;
    fU             : LREAL;
END_VAR

IF stCommand.bResetFault AND NOT bLastReset AND bFault THEN
    bFault := FALSE;
    nFaultCode := 0;
    nStalled := 0;
END_IF
bLastReset := stCommand.bResetFault;

IF stCommand.nHeartbeat <> nLastHeartbeat OR NOT bEnabled THEN
    nLastHeartbeat := stCommand.nHeartbeat;
    nStalled := 0;
ELSE
    nStalled := nStalled + 1;
END_IF

(* x - x is 0.0 for every finite x and NaN for NaN and +-inf *)
IF NOT bFault AND NOT ((stCommand.fMotorVelocity - stCommand.fMotorVelocity) = 0.0) THEN
    bFault := TRUE;
    nFaultCode := 2;
END_IF
IF nStalled >= nWatchdogCycles AND bEnabled AND NOT bFault THEN
    bFault := TRUE;
    nFaultCode := 1;
END_IF

bEnabled := stCommand.bEnable AND NOT bFault;
IF NOT bEnabled THEN
    bQuickStop := FALSE;
    fSetpoint := 0.0;
ELSIF nStalled >= nStallCycles THEN
    bQuickStop := TRUE;
    fStep := fAccelerationLimit * fCycleTime;
    IF ABS(fSetpoint) <= fStep THEN
        fSetpoint := 0.0;
    ELSIF fSetpoint > 0.0 THEN
        fSetpoint := fSetpoint - fStep;
    ELSE
        fSetpoint := fSetpoint + fStep;
    END_IF
ELSE
    bQuickStop := FALSE;
    fU := LIMIT(-fVelocityLimit, stCommand.fMotorVelocity, fVelocityLimit);
    IF (fMotorPosition >= fPositionMax AND fU > 0.0) OR (fMotorPosition <= fPositionMin AND fU < 0.0) THEN
        fU := 0.0;
    END_IF
    fSetpoint := fU;
END_IF
END_FUNCTION_BLOCK
