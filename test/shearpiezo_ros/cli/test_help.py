"""Every option and positional of every ``shearpiezo`` subcommand says what it is and, where
it has a default, shows it: found by walking the real argparse parsers, not a list."""
import argparse

import pytest

from shearpiezo_ros.cli import main

# Flags: their default is only "not given".
FLAGS = (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._StoreConstAction,
         argparse._CountAction, argparse._VersionAction)


def _walk(parser, path):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, (*path, name))
        elif not isinstance(action, argparse._HelpAction):
            yield parser, path, action


ARGUMENTS = list(_walk(main.build_parser(list(main.SUBCOMMANDS)), ('shearpiezo',)))


def _id(argument):
    _, path, action = argument
    return ' '.join((*path, action.option_strings[0] if action.option_strings else action.dest))


def _help(parser, action):
    """The help text as ``--help`` shows it (``%(default)s`` expanded)."""
    return parser._get_formatter()._expand_help(action) if action.help else ''


def _shown(value):
    if isinstance(value, float):
        return f'{value:g}'
    if isinstance(value, (list, tuple)):
        return ' '.join(map(str, value))
    return str(value)


def test_the_walk_finds_every_subcommand():
    assert {path[1] for _, path, _ in ARGUMENTS} == set(main.SUBCOMMANDS)
    assert len(ARGUMENTS) > 50


@pytest.mark.parametrize('argument', ARGUMENTS, ids=_id)
def test_each_option_and_positional_has_help(argument):
    parser, _, action = argument
    text = _help(parser, action)
    assert action.help is not argparse.SUPPRESS and len(text.split()) >= 2, text


def _has_default(action):
    """A default worth showing: a value, not "nothing given" (None, '', an empty list)
    nor a flag's off."""
    return not (action.default is None or action.default is argparse.SUPPRESS
                or action.default in ('', [], ()) or isinstance(action, FLAGS))


@pytest.mark.parametrize('argument', [a for a in ARGUMENTS if _has_default(a[2])], ids=_id)
def test_each_default_is_shown_in_the_help(argument):
    parser, _, action = argument
    text = _help(parser, action)
    assert 'default' in text and _shown(action.default) in text, (action.default, text)
