"""Cart-pole swing-up with C/GMRES (AutoGenU's example): a short table and a figure.

Usage::

    python examples/cartpole.py [--out cartpole.png] [--duration 10]
"""

from __future__ import annotations

from ccmpc.examples.cartpole_demo import main

if __name__ == "__main__":
    raise SystemExit(main())
