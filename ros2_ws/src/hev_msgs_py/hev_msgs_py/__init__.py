"""hev_msgs_py: the hev-ems topic contract (names, standard message types, QoS, conversions) and bags."""
__version__ = "0.1.0"
