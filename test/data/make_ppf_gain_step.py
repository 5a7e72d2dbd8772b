"""Regenerate ``test/data/ppf_gain_step``: a bag of the real five-process graph, in lockstep,
with the PPF gain changed from 0.1 to 0.8 asked for at 0.75 s of the 1.5 s run (it takes effect a little later: the bag says
at which sample).

    unshare -n sh -c 'ip link set lo up; .venv/bin/python test/data/make_ppf_gain_step.py'

(the network namespace keeps DDS on loopback; ROS_DOMAIN_ID defaults to 66 here). The
recorder starts first and sim_node waits for it (``wait_for_subscribers``), so the bag holds
every sample from the first; only the topics the replay tests and the README plot need are
kept, so the bag stays below 1 MB.
"""
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import yaml

HERE = pathlib.Path(__file__).resolve().parent
OUTPUT = HERE / 'ppf_gain_step'
BIN = pathlib.Path(sys.executable).parent
TOPICS = ('/sensor/voltage', '/controller/actuator_command', '/laser/tip_displacement',
          '/rig/parameter_log')
DURATION_S, CHANGE_AT_S = 1.5, 0.75


def graph_config(directory):
    from shearpiezo_ros import paths
    config = yaml.safe_load(paths.config_path('sim_rig.yaml').read_text())
    config['sim_node']['ros__parameters']['wait_for_subscribers'] = 'bag_recorder'
    config['ppf_controller']['ros__parameters'].update(enabled=True, gain=0.1)
    path = pathlib.Path(directory) / 'graph.yaml'
    path.write_text(yaml.safe_dump(config))
    return path


def set_gain_at(sim_time_s, gain):
    """Wait until /clock passes ``sim_time_s``, then set the controller's gain."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    from shearpiezo_ros import cdr, topics
    from shearpiezo_ros.param_client import ParameterClient
    rclpy.init()
    node = rclpy.create_node('make_ppf_gain_step')
    now = [0]
    node.create_subscription(Clock, topics.CLOCK.name,
                             lambda data: now.__setitem__(0, cdr.unpack_clock(data)),
                             topics.CLOCK.qos, raw=True)
    while now[0] < sim_time_s * 1e9:
        rclpy.spin_once(node, timeout_sec=0.01)
    with ParameterClient('ppf_controller', timeout_s=30.0) as client:
        ok, reason = client.set('gain', str(gain))
    node.destroy_node()
    rclpy.shutdown()
    if not ok:
        raise SystemExit(f'gain {gain} refused: {reason}')


def main():
    os.environ.setdefault('ROS_DOMAIN_ID', '66')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    shutil.rmtree(OUTPUT, ignore_errors=True)
    with tempfile.TemporaryDirectory() as tmp:
        recorder = subprocess.Popen([BIN / 'shearpiezo', 'bag', 'record', '-o', OUTPUT, *TOPICS],
                                    start_new_session=True)
        time.sleep(2.0)
        graph = subprocess.Popen([BIN / 'shearpiezo', 'graph', 'up', '--lockstep', '--duration',
                                  str(DURATION_S), '--config', graph_config(tmp)],
                                 start_new_session=True)
        set_gain_at(CHANGE_AT_S, 0.8)
        graph.wait(timeout=300)
        os.killpg(recorder.pid, signal.SIGINT)
        recorder.wait(timeout=30)
    print(f'{OUTPUT}: {sum(f.stat().st_size for f in OUTPUT.iterdir())} bytes')


if __name__ == '__main__':
    main()
