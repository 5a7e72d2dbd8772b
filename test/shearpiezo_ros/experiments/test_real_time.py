"""shearpiezo_ros.experiments.real_time: the deadline misses of the paced loop runs inside
a block, and the one line that says them."""
from shearpiezo_ros.experiments import real_time


def test_a_tally_counts_the_runs_inside_its_block_and_no_others():
    real_time.add(100, 99, 0)  # before any block: counted nowhere
    with real_time.tally(10000.0) as outer:
        real_time.add(2000, 1, 0)
        with real_time.tally(10000.0) as inner:
            real_time.add(3000, 2, 1)
        real_time.add(5000, 0, 0)
    real_time.add(100, 99, 0)
    assert outer.figures() == {'samples': 10000, 'deadline_misses': 3,
                               'miss_fraction': 3 / 10000, 'watchdog_trips': 1}
    assert inner.figures() == {'samples': 3000, 'deadline_misses': 2,
                               'miss_fraction': 2 / 3000, 'watchdog_trips': 1}


def test_the_note_says_the_misses_and_above_1_percent_that_it_was_not_real_time():
    with real_time.tally(2000.0) as counts:
        real_time.add(10000, 100, 0)
    assert counts.note() == 'real time at 2000 Hz: 100 of 10000 deadlines missed (1.000%)'
    with real_time.tally(2000.0) as counts:
        real_time.add(10000, 101, 0)
    assert counts.note().startswith('NOT REAL TIME: real time at 2000 Hz: 101 of 10000 '
                                    'deadlines missed (1.010%), over 1%')


def test_the_note_says_when_the_daqs_watchdog_cut_the_output():
    with real_time.tally(2000.0) as counts:
        real_time.add(10000, 3, 2)
    assert "the DAQ's watchdog cut the output 2 times" in counts.note()
    assert 'not the figures of the unbroken loop' in counts.note()


def test_a_tally_with_no_paced_run_reports_nothing_missed():
    with real_time.tally(2000.0) as counts:
        pass
    assert counts.figures()['miss_fraction'] == 0.0 and '0 of 0' in counts.note()
