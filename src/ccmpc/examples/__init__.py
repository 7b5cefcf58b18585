"""Standard example problems (AutoGenU's cart-pole, hexacopter, mobile robot and
pendubot), stated as OCPs.

They serve the examples, the tests and the solver benchmark; each module gives
``problem()`` (the :class:`~ccmpc.ocp.OCP`), ``SETTINGS`` (the solver settings
of AutoGenU's example) and the reference used in the cost. The mobile robot
(:mod:`ccmpc.examples.mobilerobot`) has two obstacle constraints imposed by the
Fischer-Burmeister function.
"""
