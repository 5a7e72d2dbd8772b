"""What a player sends: the merge of the chosen topics, and what lockstep playback takes."""
import re

import pytest

from shearpiezo_ros import cdr
from shearpiezo_ros.bag import ACTUATOR_COMMAND, SAMPLE_CLOCK, SENSOR_VOLTAGE, BagError, \
    playback
from shearpiezo_ros.bag.reader import open_bag


def test_the_schedule_merges_the_chosen_topics_by_log_time_voltage_first(recorded_bag):
    bag = open_bag(recorded_bag)
    sent = playback.schedule(bag, [SENSOR_VOLTAGE, SAMPLE_CLOCK])
    assert len(sent) == 4000
    assert [name for _, name, _ in sent[:4]] == [SENSOR_VOLTAGE, SAMPLE_CLOCK] * 2
    assert [t for t, _, _ in sent] == sorted(t for t, _, _ in sent)
    assert cdr.unpack_scalar(sent[2][2])[0] == 500_000


def test_lockstep_takes_other_topics_along_with_the_voltage(recorded_bag):
    playback.check_lockstep(open_bag(recorded_bag), [SENSOR_VOLTAGE, SAMPLE_CLOCK])


@pytest.mark.parametrize('names, words', [
    ([SAMPLE_CLOCK], f'the topics must include it (given: {SAMPLE_CLOCK})'),
    ([SENSOR_VOLTAGE, ACTUATOR_COMMAND], f'takes {ACTUATOR_COMMAND} from the live controller'),
])
def test_lockstep_refuses_topics_it_cannot_pace_or_would_send_twice(recorded_bag, names, words):
    with pytest.raises(BagError, match=re.escape(words)):
        playback.check_lockstep(open_bag(recorded_bag), names)
