"""``grandata completion bash|zsh|tcsh``: a shell completion script, by shtab.

Every verb's options are completed from the same argparse parsers the verbs run with::

    grandata completion bash > ~/.local/share/bash-completion/completions/grandata
    grandata completion zsh  > "${fpath[1]}/_grandata"
"""
from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``grandata completion``."""
    parser.add_argument("shell", choices=["bash", "zsh", "tcsh"], help="the shell")


def full_parser() -> argparse.ArgumentParser:
    """``grandata`` with one subparser per verb (each the verb's own parser)."""
    from grandata.cli import GLOBAL_HELP, VERBS, build_parser

    top = argparse.ArgumentParser(prog="grandata", epilog=GLOBAL_HELP)
    top.add_argument("-q", "--quiet", action="store_true")
    top.add_argument("-v", "--verbose", action="count")
    top.add_argument("--log-level", choices=["DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL"])
    top.add_argument("--debug", action="store_true")
    top.add_argument("-V", "--version", action="store_true")
    sub = top.add_subparsers(dest="verb")
    for verb, (_, help_) in VERBS.items():
        own = build_parser(verb)
        sub.add_parser(verb, help=help_, parents=[own], add_help=False,
                       description=own.description)
    return top


def run(args: argparse.Namespace) -> int:
    """Print the completion script on stdout; 0."""
    import shtab

    print(shtab.complete(full_parser(), shell=args.shell), end="")
    return 0
