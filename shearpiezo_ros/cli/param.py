"""``shearpiezo param list|get|set``: a thin client of the standard parameter services,
the same ones ``ros2 param`` calls (rcl_interfaces/srv/{List,Get,Set,Describe}Parameters).
"""
import sys

from shearpiezo_ros import param_values


def register(subparsers):
    parser = subparsers.add_parser('param', help='list, get or set a running node\'s parameters')
    verbs = parser.add_subparsers(dest='verb', required=True)
    for verb, extra in (('list', ()), ('get', ('name',)), ('set', ('name', 'value'))):
        p = verbs.add_parser(verb)
        p.add_argument('node', help='node name, e.g. /ppf_controller')
        for arg in extra:
            p.add_argument(arg)
        p.add_argument('--timeout', type=float, default=5.0, help='seconds to wait (default 5)')
        p.set_defaults(func=run)


def run(args):
    from shearpiezo_ros.param_client import ParameterClient
    with ParameterClient(args.node, args.timeout) as client:
        if args.verb == 'list':
            for name in client.list():
                print(f'  {name}')
            return 0
        if args.verb == 'get':
            print(param_values.describe(client.get(args.name)))
            return 0
        ok, reason = client.set(args.name, args.value)
    if ok:
        print('Set parameter successful')
        return 0
    print(f'Setting parameter failed: {reason}', file=sys.stderr)
    return 1
