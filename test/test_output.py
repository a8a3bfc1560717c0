"""The progress line of the long commands (tools/output.Progress), on a fake terminal."""

import io

import pytest

from planar_arm_sim.tools.output import Progress


class Terminal(io.StringIO):
    """A stream that says it is a terminal, and keeps what was written."""

    encoding = 'utf-8'

    def isatty(self) -> bool:
        return True


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def last_line(stream: io.StringIO) -> str:
    return stream.getvalue().split('\r')[-1]


def test_counts_and_eta_from_the_average_rate():
    out, clock = Terminal(), Clock()
    with Progress('reproduce', 7, 'cases', stream=out, clock=clock, columns=100) as bar:
        assert 'ETA ?' in last_line(out) and '0/7 cases' in last_line(out)
        assert bar.eta_s() is None
        clock.now += 10.0
        bar.advance()  # 1 of 7 in 10 s: 6 more at that rate
        assert bar.eta_s() == pytest.approx(60.0)
        assert '1/7 cases [00:10, ETA 01:00]' in last_line(out)
        bar.note('fig3')
        assert last_line(out).endswith(', fig3')
        clock.now += 10.0
        bar.set(2.5)  # part-way through: 2.5 of 7 in 20 s, the count shows the whole ones
        assert bar.eta_s() == pytest.approx(20.0 * 4.5 / 2.5)
        assert '2/7 cases [00:20, ETA 00:36]' in last_line(out)
    # one line redrawn in place, cleared at the end: nothing is left on the terminal
    assert '\n' not in out.getvalue()
    assert last_line(out) == '' and out.getvalue().endswith(' \r')


def test_a_redraw_is_at_most_ten_a_second_but_the_end_always_shows():
    out, clock = Terminal(), Clock()
    bar = Progress('sweep', 4, 'grid points', stream=out, clock=clock, columns=100)
    bar.set(1)
    bar.set(2)  # same instant: not redrawn
    assert out.getvalue().count('\r') == 1 and '1/4' in last_line(out)
    bar.set(4)
    assert '4/4 grid points' in last_line(out) and '100%' in last_line(out)


def test_the_line_fits_the_terminal():
    out = Terminal()
    bar = Progress('bench', 6, 'sections', stream=out, clock=Clock(), columns=60)
    bar.note('loop: two processes recording, under 4 CPU burners')
    assert 0 < len(last_line(out)) <= 59


@pytest.mark.parametrize('stream, quiet', [(Terminal(), True), (io.StringIO(), False)])
def test_quiet_or_not_a_terminal_writes_nothing(stream, quiet):
    clock = Clock()
    with Progress('sweep', 10, 'grid points', quiet=quiet, stream=stream, clock=clock) as bar:
        assert not bar.shown
        clock.now += 5.0
        bar.set(5)
        bar.note('x')
        assert bar.eta_s() == pytest.approx(5.0)  # the count goes on: only nothing is drawn
    assert stream.getvalue() == ''
