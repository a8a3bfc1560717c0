"""Helpers the offline tests share: the CLI run in this process, the paper's URDF made exact."""

from __future__ import annotations

from typing import Any, Sequence

from planar_arm_sim.tools.cli import main


def run_cli(argv: Sequence[str], capsys: Any) -> tuple[int, str, str]:
    """Run main() in-process: (exit code, stdout, stderr); argparse errors exit via SystemExit."""
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def without_tip_mass(xml: str) -> str:
    """Set the paper URDF's negligible tip inertial to zero: eq. (101) exactly."""
    tip = xml[xml.index('<link name="tip">'):]
    bare = tip.replace('<mass value="1e-12"/>', '<mass value="0"/>').replace('1e-15', '0')
    assert bare != tip
    return xml.replace(tip, bare)
