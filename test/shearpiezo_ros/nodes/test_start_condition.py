"""The start condition of a source waiting for its recorders (no DDS: a fake node)."""
import json

from shearpiezo_ros.nodes import start_condition
from shearpiezo_ros.nodes.start_condition import NamedSubscribers


class Answer:
    def __init__(self, counts):
        self.message = json.dumps(counts)


class PendingCall:
    def __init__(self):
        self.callbacks, self.answer = [], None

    def add_done_callback(self, callback):
        self.callbacks.append(callback)

    def result(self):
        return self.answer

    def answer_with(self, counts):
        self.answer = Answer(counts)
        for callback in self.callbacks:
            callback(self)


class RecorderClient:
    """A recorder's ~/matched service whose calls stay pending until answered."""

    def __init__(self):
        self.calls, self.removed = [], []

    def service_is_ready(self):
        return True

    def call_async(self, _request):
        self.calls.append(PendingCall())
        return self.calls[-1]

    def remove_pending_request(self, future):
        self.removed.append(future)


class SourceNode:
    def __init__(self):
        self.clients = []

    def create_client(self, _type, _name):
        self.clients.append(RecorderClient())
        return self.clients[-1]

    def count_publishers(self, _topic):
        return 1

    def get_node_names(self):
        return ['bag_recorder']


def test_a_lost_answer_is_asked_again_and_the_new_answer_makes_it_ready(monkeypatch):
    """Seen under load: the recorder's answer was lost ('failed to send response') and the
    source waited for it for ever, so the graph never started."""
    now = [100.0]
    monkeypatch.setattr(start_condition.time, 'monotonic', lambda: now[0])
    node = SourceNode()
    condition = NamedSubscribers(node, ['bag_recorder'])
    (client,) = node.clients
    assert not condition.ready() and len(client.calls) == 1
    now[0] += start_condition.RESEND_S / 2
    assert not condition.ready() and len(client.calls) == 1  # still waiting for that one
    now[0] += start_condition.RESEND_S
    assert not condition.ready() and len(client.calls) == 2  # the first one's answer is lost
    assert client.removed == [client.calls[0]]
    client.calls[1].answer_with({'/actuator/applied_voltage': 1})
    assert condition.ready()


def test_an_answer_that_comes_late_after_a_resend_is_still_taken():
    node = SourceNode()
    condition = NamedSubscribers(node, ['bag_recorder'])
    condition.ready()
    node.clients[0].calls[0].answer_with({'/actuator/applied_voltage': 0})
    assert not condition.ready()  # matched to none of the publishers the source sees yet
    node.clients[0].calls[1].answer_with({'/actuator/applied_voltage': 1})
    assert condition.ready()


def test_what_holds_the_start_is_said_per_recorder_and_topic():
    """A start held beside a busy loop for 120 s said only 'wait_for_subscribers'."""
    node = SourceNode()
    condition = NamedSubscribers(node, ['bag_recorder', 'other_recorder'])
    condition.ready()
    assert condition.unready_detail() == ('bag_recorder has not said what it matched; '
                                          'other_recorder is not on the graph')
    node.clients[0].calls[0].answer_with({'/rosout': 0, '/sensor/voltage': 1})
    node.clients[1].calls[0].answer_with({'/rosout': 1})
    assert not condition.ready()
    assert condition.unready_detail() == 'bag_recorder matched 0 of the 1 publishers of /rosout'
    node.clients[0].calls[1].answer_with({'/rosout': 1, '/sensor/voltage': 1})
    assert condition.ready() and condition.unready_detail() == ''
