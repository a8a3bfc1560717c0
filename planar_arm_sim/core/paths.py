"""The one check of an output name given on a command line, made before anything is.

Every option that names an output goes through :func:`output_path`: ``recorder -o``, ``arm
--record``, ``planar_arm demo --record`` and the launch file's ``record`` (a new bag directory),
``simulate --csv`` and ``analyze --plot`` (a file), ``sweep --out`` and ``reproduce --out`` (a
directory), ``bench --write`` and ``--logs``. An empty name, a component longer than the file
system's PC_NAME_MAX, a path longer than PC_PATH_MAX, a bag directory that exists, a file where
a directory is needed (or the reverse) and a nearest existing directory that cannot be written
are each one line naming the name and the limit, so a refused output leaves nothing half made
and no traceback. No ROS here: the tools and the nodes share it.
"""

from __future__ import annotations

import os
from pathlib import Path

from planar_arm_sim.errors import OutputPathError

SHOWN = 40  # characters of a long name that a refusal shows


def _shown(text: str) -> str:
    return repr(text if len(text) <= SHOWN else text[:SHOWN] + '...')


def output_path(text: str, label: str, *, directory: bool = False, new: bool = False,
                parents: bool | None = None, error: type[Exception] = OutputPathError) -> Path:
    """Return ``text`` as the Path of an output that can be made there; else raise ``error``.

    ``directory``: the output is a directory; else a file. ``new``: it must not exist yet (a
    bag: never overwritten). ``parents``: the directories missing on the way are made (default:
    for a directory, as ``mkdir(parents=True)``); else the output's own directory must exist.
    The message starts with ``label`` (the option) and names the path as given.
    """
    parents = directory if parents is None else parents
    kind = 'directory' if directory else 'file'
    if text == '':
        raise error(f'{label}: an empty name is no path: give a {kind} name')
    full = os.path.abspath(text)
    length = len(os.fsencode(full))
    path_max = os.pathconf('/', 'PC_PATH_MAX')
    if length >= path_max:  # the limit counts the terminating NUL
        raise error(f'{label}: {_shown(text)} is {length} bytes as an absolute path, more than '
                    f'{path_max - 1} (PC_PATH_MAX {path_max}, with the terminating NUL)')
    parts = Path(full).parts
    base = Path(parts[0])  # the nearest existing directory: its file system's limits hold
    missing: list[str] = []
    for i, part in enumerate(parts[1:], start=1):
        name_max = os.pathconf(base, 'PC_NAME_MAX')
        size = len(os.fsencode(part))
        if size > name_max:
            raise error(f'{label}: the name {_shown(part)} is {size} bytes, more than {name_max} '
                        f'(PC_NAME_MAX of {base})')
        here = base / part
        if missing or not os.path.lexists(here):
            missing.append(part)
        elif here.is_dir():
            base = here
        elif i < len(parts) - 1:
            raise error(f'{label}: {here} is not a directory (in {text})')
    target = Path(text)
    if not missing:  # the output itself exists
        if new:
            raise error(f'{label}: output directory {text} already exists; bags are never '
                        'overwritten')
        if directory and not target.is_dir():
            raise error(f'{label}: {text} exists and is not a directory')
        if not directory and target.is_dir():
            raise error(f'{label}: {text} is a directory')
        if not os.access(target, os.W_OK | (os.X_OK if directory else 0)):
            raise error(f'{label}: {text} exists and is not writable')
        return target
    if len(missing) > 1 and not parents:
        raise error(f'{label}: {base / missing[0]} does not exist (the directory of {text})')
    if not os.access(base, os.W_OK | os.X_OK):
        raise error(f'{label}: cannot make {text}: {base} is not writable')
    return target
