(* The symbols the ADS bridge reads and writes (names as in jlo_hw/config/symbol_map.yaml:
   GVL_JLO.stState.fMotorPosition, ...). Link the I/O of the drive, the encoders and the loadcell
   to stState in the PLC program (MAIN); FB_JloDrive writes the velocity setpoint to the drive. *)
{attribute 'qualified_only'}
VAR_GLOBAL
    stState   : ST_JloState;
    stCommand : ST_JloCommand;
END_VAR
