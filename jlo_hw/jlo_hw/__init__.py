"""The JLO on hardware: ``ads_bridge`` (the plant on the graph, backed by a TwinCAT 3 PLC over ADS),
the PLC contract (``plc/``: Structured Text template; ``symbol_map``; ``plc_logic``) and
``plc_emulator`` (a TwinCAT stand-in speaking real ADS over TCP). See docs/hardware.md."""
