"""One rclpy node inside the test process, spun by a background executor thread."""
import os
import threading

_state = {}


def node():
    """The probe node of the current ROS_DOMAIN_ID: created on first use, and again after a
    process of its domain was SIGKILLed (:func:`outlived_a_killed_process`); the one of
    another domain is shut down."""
    domain = os.environ['ROS_DOMAIN_ID']
    if _state.get('domain') != domain or _state.get('outlived_a_kill'):
        shutdown()
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        context = rclpy.Context()
        rclpy.init(context=context)
        probe = rclpy.create_node('shearpiezo_test_probe', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        thread = threading.Thread(target=_spin, args=(executor, context), daemon=True)
        thread.start()
        _state.update(node=probe, context=context, executor=executor, thread=thread,
                      domain=domain)
    return _state['node']


def _spin(executor, context):
    """Spin until shutdown. A test destroys its subscriptions from its own thread, and one
    destroyed while the executor builds its wait set raises InvalidHandle there: seen under
    load, it ended executor.spin() and left every later test of the session deaf."""
    from rclpy.exceptions import InvalidHandle
    from rclpy.executors import ExternalShutdownException, ShutdownException
    while context.ok():
        try:
            executor.spin_once(timeout_sec=0.1)
        except InvalidHandle:
            continue
        except (ShutdownException, ExternalShutdownException):
            return
        except RuntimeError:  # rclpy's RCLError: the context was shut down meanwhile
            if context.ok():
                raise
            return


def outlived_a_killed_process():
    """A process was SIGKILLed beside the probe: the next test gets a new probe. A Fast DDS
    participant that outlives a killed one may keep writing to the dead one's shared-memory
    port after a new process took it over (eProsima/Fast-DDS#5053): seen in the suite, the
    recorder started right after a killed one matched every /parameter_events publisher
    sim_node saw but one, for 117 s, and the run never started."""
    if 'node' in _state:
        _state['outlived_a_kill'] = True


def spinning():
    """Whether the probe's executor thread is still alive."""
    return _state['thread'].is_alive()


def shutdown():
    """Stop the probe so its Fast DDS files are released before clean-up."""
    if 'node' in _state:
        _state['executor'].shutdown(timeout_sec=2.0)
        _state['node'].destroy_node()
        _state['context'].try_shutdown()
        _state['thread'].join(timeout=2.0)
        _state.clear()


class Recording:
    """Record stamped scalar topics on the probe node: ``{topic name: [(stamp_ns, value)]}``."""

    def __init__(self, probe, recorded):
        from shearpiezo_ros import topics
        self.rows = {t.name: [] for t in recorded}
        self._probe = probe
        self._subs = [probe.create_subscription(
            t.type, t.name, lambda m, rows=self.rows[t.name]: rows.append(
                (topics.stamp_ns(m), m.vector.x)), t.qos) for t in recorded]

    def close(self):
        for sub in self._subs:
            self._probe.destroy_subscription(sub)
        self._subs = []

    def series(self, topic):
        """(time_s, values) sorted by stamp, as lists."""
        rows = sorted(self.rows[topic.name])
        return [s * 1e-9 for s, _ in rows], [v for _, v in rows]
