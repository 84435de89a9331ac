"""
Entry point of the `optimiser` executable, light on purpose.

The signal handlers are installed before the heavy imports (rclpy, lowthrust_core with
scipy and heyoka take about a second), so a SIGINT or SIGTERM that arrives during start-up
also ends the node cleanly with exit code 0 instead of a KeyboardInterrupt traceback.
"""

import signal
import sys
import threading


def optimiser(args=None):
    """Run the lowthrust_optimiser node until SIGINT or SIGTERM; return the exit code."""
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    from lowthrust_ros import node
    return node.main(args, stop)


if __name__ == '__main__':
    sys.exit(optimiser())
