"""Online replay: the shipped bag's V_s played in lockstep into a live ppf_controller, whose
commands must equal the recorded ones bit for bit."""
import pathlib
import time

import pytest

from harness.processes import wait_until
from shearpiezo_ros import paths, topics
from shearpiezo_ros.bag import ACTUATOR_COMMAND
from shearpiezo_ros.bag.reader import open_bag

SHIPPED = pathlib.Path(__file__).resolve().parents[1] / 'data' / 'ppf_gain_step'


class Progress:
    """What the recorder says it wrote (``/bag_recorder/progress``: the newest sample written
    on every per-sample topic), heard from the start so that no acknowledgement is missed."""

    def __init__(self, probe):
        self.written_ns, self._probe = -1, probe
        self._sub = probe.create_subscription(
            topics.RECORDER_PROGRESS.type, topics.RECORDER_PROGRESS.name, self._heard,
            topics.RECORDER_PROGRESS.qos)

    def _heard(self, message):
        self.written_ns = max(self.written_ns, topics.time_ns(message.clock))

    def stop_when_written(self, processes, recorder, last_ns):
        """Ctrl-C ``recorder`` once it wrote every sample up to ``last_ns``: a Ctrl-C ends
        a recording at once, and a recorder lagging behind the player would lose the rest."""
        wait_until(lambda: self.written_ns >= last_ns, 60, what='the recorder wrote the bag')
        self._probe.destroy_subscription(self._sub)
        processes.stop(recorder)


def last_stamp_ns(*names):
    return max(int(open_bag(SHIPPED).scalars(name).stamp_ns.max()) for name in names)


def recorder_and_controller(processes, probe, output, names):
    """A recorder of topics ``names`` and a live ppf_controller, matched."""
    recorder = processes.start('bag_recorder', '--ros-args', '-p', f'output:={output}',
                               '-p', f'topics:={",".join(names)}')
    processes.start('ppf_controller', '--ros-args', '--params-file',
                    str(paths.config_path('sim_rig.yaml')))  # gain 0.3, disabled: the bag sets
    wait_until(lambda: probe.count_publishers(topics.ACTUATOR_COMMAND.name) > 0 and
               all(probe.count_subscribers(name) > 0 for name in names), 20,
               what='the controller and the recorder')
    return recorder


def assert_live_commands_are_the_recorded(live_bag):
    answers = open_bag(live_bag).scalars(ACTUATOR_COMMAND)
    live = dict(zip(answers.stamp_ns.tolist(), answers.value.tolist()))
    recorded = open_bag(SHIPPED).scalars(ACTUATOR_COMMAND)
    assert len(live) == len(recorded.stamp_ns) == 3000
    differing = [(int(s), v, live.get(int(s))) for s, v in zip(recorded.stamp_ns,
                                                                recorded.value)
                 if live.get(int(s)) != v]
    assert not differing, differing[:3]


def test_a_live_controller_fed_the_bag_in_lockstep_sends_the_recorded_commands(
        processes, probe_node, tmp_path):
    """The live commands are recorded by bag_recorder (the probe is too slow for the
    lockstep rate) and compared with the bag's, sample by sample."""
    recorder = recorder_and_controller(processes, probe_node, tmp_path / 'live',
                                       [topics.ACTUATOR_COMMAND.name])
    progress = Progress(probe_node)
    player = processes.start('bag_player', '--ros-args', '-p', f'bag:={SHIPPED}',
                             '-p', 'lockstep:=true', '-p', 'wait_for_subscribers:=bag_recorder')
    player.wait(timeout=120)
    assert player.returncode == 0, processes.log(player)
    progress.stop_when_written(processes, recorder, last_stamp_ns(ACTUATOR_COMMAND))
    assert_live_commands_are_the_recorded(tmp_path / 'live')


def test_bag_play_lockstep_sends_the_other_chosen_topics_along_with_each_sample(
        processes, probe_node, tmp_path):
    """`shearpiezo bag play --lockstep --topics /sensor/voltage /laser/tip_displacement`:
    the controller paces the voltage samples and answers as recorded; every laser sample
    is republished, with its stamp and value."""
    recorder = recorder_and_controller(processes, probe_node, tmp_path / 'live',
                                       [topics.ACTUATOR_COMMAND.name, topics.TIP_LASER.name])
    progress = Progress(probe_node)
    player = processes.start('shearpiezo', 'bag', 'play', str(SHIPPED), '--lockstep',
                             '--topics', topics.SENSOR_VOLTAGE.name, topics.TIP_LASER.name,
                             '--wait-for', 'bag_recorder')
    player.wait(timeout=120)
    assert player.returncode == 0, processes.log(player)
    progress.stop_when_written(processes, recorder,
                               last_stamp_ns(ACTUATOR_COMMAND, topics.TIP_LASER.name))
    assert_live_commands_are_the_recorded(tmp_path / 'live')
    original = open_bag(SHIPPED).scalars(topics.TIP_LASER.name)
    replayed = open_bag(tmp_path / 'live').scalars(topics.TIP_LASER.name)
    assert replayed.stamp_ns.tolist() == original.stamp_ns.tolist()
    assert replayed.value.tolist() == original.value.tolist()


@pytest.mark.parametrize('chosen, words', [
    ([topics.TIP_LASER.name], 'the topics must include it'),
    ([topics.SENSOR_VOLTAGE.name, topics.ACTUATOR_COMMAND.name], 'from the live controller'),
])
def test_bag_play_lockstep_refuses_topics_it_cannot_pace_in_one_line(processes, chosen, words):
    player = processes.start('shearpiezo', 'bag', 'play', str(SHIPPED), '--lockstep',
                             '--topics', *chosen)
    player.wait(timeout=60)
    lines = processes.log(player).strip().splitlines()
    assert player.returncode == 2 and len(lines) == 1 and words in lines[0], lines
    assert lines[0].startswith('shearpiezo bag play: error: lockstep playback'), lines


def test_timed_playback_republishes_every_message_with_its_timing_and_a_clock(
        processes, tmp_path):
    """``shearpiezo bag play --wait-for bag_recorder``, as the README shows it, into a
    recorder started beside it: the player waits for the recorder, whenever it is found."""
    recorder = processes.start('bag_recorder', '--ros-args', '-p', f'output:={tmp_path / "re"}',
                               '-p', 'topics:=/sensor/voltage,/laser/tip_displacement,/clock')
    started = time.monotonic()
    player = processes.start('shearpiezo', 'bag', 'play', str(SHIPPED), '--wait-for',
                             'bag_recorder', '--topics', '/sensor/voltage',
                             '/laser/tip_displacement')
    player.wait(timeout=60)
    took_s = time.monotonic() - started
    assert player.returncode == 0, processes.log(player)
    processes.stop(recorder)
    original, replayed = open_bag(SHIPPED), open_bag(tmp_path / 're')
    for name in ('/sensor/voltage', '/laser/tip_displacement'):
        a, b = original.scalars(name), replayed.scalars(name)
        assert a.stamp_ns.tolist() == b.stamp_ns.tolist() and a.value.tolist() == b.value.tolist()
    clock = replayed.log_times()[topics.CLOCK.name]
    assert len(clock) > 100 and clock.max() >= 1.4e9  # the bag's time, ~1.5 s of it
    assert took_s > 1.4  # at the bag's own pace, not as fast as possible


def test_bag_play_of_a_missing_bag_is_one_line_and_a_non_zero_exit(processes, tmp_path):
    player = processes.start('shearpiezo', 'bag', 'play', str(tmp_path / 'nothing'))
    player.wait(timeout=60)
    lines = processes.log(player).strip().splitlines()
    assert player.returncode != 0 and len(lines) == 1 and 'nothing' in lines[0], lines


def test_bag_play_loop_plays_the_bag_again_and_again_until_stopped(processes, tmp_path,
                                                                  probe_node):
    """`bag play --rate 4 --loop`: pass after pass of the same messages, each a quarter of
    the bag's 1.5 s, until Ctrl-C."""
    original = open_bag(SHIPPED).scalars('/sensor/voltage')
    heard = []  # what the player sent, as the probe hears it: three passes, then stop
    sub = probe_node.create_subscription(topics.SENSOR_VOLTAGE.type, topics.SENSOR_VOLTAGE.name,
                                         lambda _: heard.append(1), topics.SENSOR_VOLTAGE.qos)
    recorder = processes.start('bag_recorder', '--ros-args', '-p', f'output:={tmp_path / "re"}',
                               '-p', 'topics:=/sensor/voltage')
    player = processes.start('shearpiezo', 'bag', 'play', str(SHIPPED), '--rate', '4',
                             '--loop', '--topics', '/sensor/voltage', '--wait-for',
                             'bag_recorder')
    wait_until(lambda: len(heard) >= 3 * len(original.stamp_ns) or player.poll() is not None,
               60, what='three passes played')
    probe_node.destroy_subscription(sub)
    assert player.poll() is None, processes.log(player)  # looping, not finished
    assert processes.stop(player) == 0, processes.log(player)
    processes.stop(recorder)
    replayed = open_bag(tmp_path / 're').scalars('/sensor/voltage')
    seen = {}
    for stamp, value in zip(replayed.stamp_ns.tolist(), replayed.value.tolist()):
        seen.setdefault(stamp, []).append(value)
    passes = min(len(seen.get(s, ())) for s in original.stamp_ns.tolist())
    assert passes >= 2, {len(v) for v in seen.values()}
    assert all(values == [value] * len(values) for value, values in
               zip(original.value.tolist(), (seen[s] for s in original.stamp_ns.tolist())))
