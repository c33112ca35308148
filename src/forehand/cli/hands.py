"""``forehand hands``: being built this session (issue 25/26); the owner replaces this module."""

from __future__ import annotations

import argparse


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("hands", help="(being built)")
    p.set_defaults(run=lambda args: 2)
