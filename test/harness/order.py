"""The order in which `make test` starts the test files."""

# `make test` hands whole files to its workers (--dist loadfile), longest first, so that
# no worker is left alone with a long file at the end: these, slowest first as measured
# (`make test PYTEST_ARGS=--durations=0`, three live workers: summed seconds 163 down to 15),
# then the other live files, then the fast tier's many short files.
FIRST_FILES = ('package/test_readme_commands.py', 'system/test_experiments.py',
               'system/test_bags.py', 'system/test_rig_loop.py', 'system/test_view.py',
               'system/test_safety_live.py', 'bench/test_bench_smoke.py',
               'package/test_model_cli_errors.py', 'system/test_stopping.py',
               'system/test_bags_recording_ends.py', 'package/test_bag_cli.py',
               'system/test_param_cli.py', 'system/test_demo.py', 'system/test_closed_loop.py',
               'system/test_bags_killed.py', 'system/test_bags_replay.py',
               'package/test_node_params_files.py', 'system/test_sample_rates.py',
               'package/test_ros2_run.py', 'package/test_graph_cli.py',
               'bench/test_bench_pacing.py')
