"""Output: results to clients as TUIO over OSC over UDP.

``osc`` and ``tuio`` encode (pure: values in, bytes out); ``transport`` sends datagrams over
UDP; ``listen`` is a small TUIO client (decoding with python-osc, an independent parser).
"""
