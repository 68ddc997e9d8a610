(* The command the ADS bridge sum-writes every cycle, with its heartbeat. *)
TYPE ST_JloCommand :
STRUCT
    fMotorVelocity : LREAL;  (* desired motor velocity [rad/s], already clamped by the bridge *)
    nHeartbeat     : UDINT;  (* +1 every bridge cycle; a value that stops changing is a dead bridge *)
    bEnable        : BOOL;   (* the bridge's drive is enabled (only ever after jlo/drive/enable) *)
    bResetFault    : BOOL;   (* rising edge clears a fault (jlo/drive/reset_fault) *)
END_STRUCT
END_TYPE
