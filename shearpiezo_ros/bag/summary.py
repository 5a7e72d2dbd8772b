"""What ``shearpiezo bag info`` prints: topics, types, counts, duration, rates, storage,
metadata version, parameter changes, and any damage."""
from shearpiezo_ros.bag import PARAMETER_LOG, parameters


def summarise(bag):
    """A JSON-able dict describing ``bag`` (times in s, rates in messages/s)."""
    first, last = None, None
    topics = []
    all_times = bag.log_times()
    for name, info in sorted(bag.topics.items()):
        times = all_times[name]
        if len(times):
            first = times[0] if first is None else min(first, times[0])
            last = times[-1] if last is None else max(last, times[-1])
        span_s = (times[-1] - times[0]) * 1e-9 if len(times) > 1 else 0.0
        topics.append({'name': name, 'type': info.msgtype, 'count': len(times),
                       'rate_hz': (len(times) - 1) / span_s if span_s > 0 else 0.0})
    result = {'path': str(bag.path), 'storage': bag.storage, 'metadata_version': bag.version,
              'start_s': (first or 0) * 1e-9,
              'duration_s': (last - first) * 1e-9 if first is not None else 0.0,
              'messages': sum(t['count'] for t in topics), 'topics': topics,
              'damage': bag.damage, 'parameter_changes': []}
    if PARAMETER_LOG in bag.topics:
        result['parameter_changes'] = [
            {'stamp_s': c.stamp_ns * 1e-9, 'node': c.node, 'values': c.values}
            for c in parameters.changes(bag) if not c.initial]
    return result


def format_summary(s):
    """The summary as text for a terminal."""
    version = s['metadata_version'] if s['metadata_version'] is not None else 'none'
    lines = [f"bag:      {s['path']}", f"storage:  {s['storage']}, metadata version {version}",
             f"duration: {s['duration_s']:.6f} s from {s['start_s']:.6f} s, "
             f"{s['messages']} messages"]
    if s['damage']:
        lines.append(f"damage:   {s['damage']}")
    width = max([len(t['name']) for t in s['topics']] + [5])
    lines.append(f"{'topic':<{width}}  {'count':>8}  {'rate Hz':>9}  type")
    lines += [f"{t['name']:<{width}}  {t['count']:>8}  {t['rate_hz']:>9.1f}  {t['type']}"
              for t in s['topics']]
    lines.append(f"parameter changes: {len(s['parameter_changes'])}")
    lines += [f"  at {c['stamp_s']:.6f} s {c['node']}: "
              + ', '.join(f'{k} = {v!r}' for k, v in c['values'].items())
              for c in s['parameter_changes']]
    return '\n'.join(lines)
