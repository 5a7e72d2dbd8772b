"""``graph up``'s look on DDS for rig nodes of another machine (those of this one hold a
claim, ``shearpiezo_ros.claims``, seen at once), in a process of its own: ``python -m
shearpiezo_ros.cli.discovery_check [WAIT_S]`` prints the names it found, one per line.

Why a process and not a thread of ``graph up``: importing rclpy loads its C libraries with
the interpreter's lock held, for 0.5 s and more on a loaded machine, and a thread doing it
kept ``graph up``'s signal handler from running, so a Ctrl-C during start-up took over 2 s.
A process is stopped by a signal whatever it is doing.
"""
import sys
import time

from shearpiezo_ros import signals
from shearpiezo_ros.params_files import NODE_NAMES

# Discovery on loopback took 1.3 s to 2.9 s on the loaded 2-core machine, and once more
# than 3 s in a suite run. The nodes import and build meanwhile.
WAIT_S = 3.0


def running_rig_nodes(wait_s=WAIT_S):
    """Names of the rig's nodes that DDS discovery finds within ``wait_s`` [s]."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from shearpiezo_ros import tool_node
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = tool_node.create('shearpiezo_graph_check', context)
        deadline = time.monotonic() + wait_s
        found = set()
        while not found and time.monotonic() < deadline:
            time.sleep(0.05)
            found = set(node.get_node_names()) & set(NODE_NAMES)
        node.destroy_node()
        return found
    finally:
        context.try_shutdown()


def main(argv=None):
    """``argv``: [wait_s]. Exit 0 with the names found on stdout; 2 with rcl's reason (a
    bad ROS_DOMAIN_ID) as one line on stderr; 128 + N, silently, on stop signal N (``graph
    up`` says it)."""
    argv = sys.argv[1:] if argv is None else argv
    wait_s = float(argv[0]) if argv else WAIT_S
    try:
        signals.die_with_graph()
        # With the default dispositions still in force, a stop signal during this import
        # ends the process at once; later ones raise Stopped, which shuts rcl down.
        import rclpy  # noqa: F401
        signals.install()
        found = running_rig_nodes(wait_s)
    except signals.Stopped as stopped:
        return stopped.exit_code
    except RuntimeError as error:  # rcl's reason, without its source location
        print(str(error).split(', at ')[0], file=sys.stderr)
        return 2
    print('\n'.join(sorted(found)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
