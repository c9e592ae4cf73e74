"""Figures and movies of results; they read Trajectory objects and never integrate."""
