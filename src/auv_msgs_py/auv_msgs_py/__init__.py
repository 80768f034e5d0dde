"""The graph contract of the AUV stack: topic names, QoS, frame ids, parameter helpers and
numpy <-> message conversions.
"""
