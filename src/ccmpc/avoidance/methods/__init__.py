"""Avoidance methods, one module each (see :mod:`ccmpc.avoidance.registry`)."""
