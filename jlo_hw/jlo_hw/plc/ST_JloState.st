(* The state the ADS bridge sum-reads every cycle (jlo/state and the drive's status).
   SI units, as the default symbol map (jlo_hw/config/symbol_map.yaml) expects; a project that keeps
   other units or signs maps them there (scale, sign) instead of changing this struct. *)
TYPE ST_JloState :
STRUCT
    nCycle         : UDINT;  (* PLC task cycles since start: the bridge faults the drive when it stands still *)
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
END_STRUCT
END_TYPE
