"""The vehicle: airframes (data), conventions, rotations and the state equations."""
