"""mgsim: simulator and control-design testbed for inverter-interfaced AC microgrids."""

__version__ = "0.1.0"
