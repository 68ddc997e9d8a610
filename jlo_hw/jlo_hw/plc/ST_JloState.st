(* The state the ADS bridge sum-reads every cycle (jlo/state and the drive's status).
   SI units, as the default symbol map (jlo_hw/config/symbol_map.yaml) expects; a project that keeps
   other units or signs maps them there (scale, sign) instead of changing this struct. *)
TYPE ST_JloState :
STRUCT
    nCycle         : UDINT;  (* the PLC task's cycle counter, _TaskInfo[GETCURTASKINDEXEX()].CycleCount: the
                                time base of the samples (nCycle x cycle time); the bridge marks a cycle it read
                                twice or never and faults the drive when the counter stands still *)
    fMotorPosition : LREAL;  (* theta_m [rad], 0 = cable just taut *)
    fMotorVelocity : LREAL;  (* dtheta_m [rad/s] *)
    fAnklePosition : LREAL;  (* theta_e [rad], positive = dorsiflexion *)
    fAnkleVelocity : LREAL;  (* dtheta_e [rad/s] *)
    fMotorTorque   : LREAL;  (* tau_m [N m] (Eq. 2.4; from the drive's current, Eq. 2.7) *)
    fSpringTorque  : LREAL;  (* tau_s [N m], the loadcell *)
    bEnabled       : BOOL;   (* FB_JloDrive applies the command *)
    bFault         : BOOL;   (* FB_JloDrive is in fault (nFaultCode says why) *)
    nFaultCode     : UDINT;  (* 0 none, 1 heartbeat (watchdog), 2 non-finite command *)
    bQuickStop     : BOOL;   (* the setpoint ramps to 0: the heartbeat stalled *)
    fSetpoint      : LREAL;  (* [rad/s] the velocity setpoint the drive held while this state was reached:
                                FB_JloDrive's fSetpoint of the cycle before nCycle (0 while disabled) *)
    nSetpointCycle : UDINT;  (* the first cycle (nCycle's count) FB_JloDrive gave fSetpoint in, held since:
                                with it the setpoint of a cycle the bridge never read is known too *)
END_STRUCT
END_TYPE
