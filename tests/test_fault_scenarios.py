"""The fault scenarios of benchmarks/bench_fault_scenarios.py, short: a few faults, one seed each,
on the lockstep board with moving axes and random valid traffic (docs/faults.md). Each must be
survived: every packet answered that no lost or flipped byte touched, the axes stopped with the
fault's Hardware Error Status bit where it calls for it, the limits held, REBOOT recovering."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
from avr_support import requires_avr

PATH = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_fault_scenarios.py"
_spec = importlib.util.spec_from_file_location("bench_fault_scenarios", PATH)
scenarios = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = scenarios  # (its dataclasses look their module up)
_spec.loader.exec_module(scenarios)


@pytest.mark.parametrize("name", ["loss", "noise-burst", "bridge", "brownout", "stall"])
def test_the_board_survives_the_fault(name):
    result = scenarios.run_scenario(scenarios.BY_NAME[name], seed=1)
    assert result.survived, result.failures
    if scenarios.BY_NAME[name].bit:
        assert result.reaction_s is not None


def test_a_dead_encoder_channel_stops_the_axis_before_it_runs_away():
    """Channel A stuck: the count stands while the shaft turns. The tick's dead-channel check
    stops the axis within tens of ms (measured 32.6 / 53.1 ms median / p99 over 20 seeds), where
    only the stall check's 1 s did, the shaft ~306 000 counts past its limits by then."""
    result = scenarios.run_scenario(scenarios.BY_NAME["dead"], seed=1)
    assert result.survived, result.failures
    assert result.reaction_s < 0.1


def test_a_missed_answer_is_a_failure():
    """The judge is not blind: a fault that calls for no bit, whose run a host request goes
    unanswered in, is not survived (the board's answers thrown away as a lost wire would)."""

    class Deaf(scenarios._Run):
        def check_answers(self, t):
            self.board.read()  # nothing reaches the host, and no wire fault excuses it
            return super().check_answers(t)

    from sim_device.board import Board

    with Board(axes=scenarios.AXES, fault_seed=1) as board:
        result = Deaf(board, scenarios.BY_NAME["delay"], 1).run()
    assert not result.survived and "expected [1, 2, 3" in result.failures[0]


@requires_avr()
def test_reboot_of_turning_axes_on_the_mega_keeps_their_counts():
    """The avr tier, the run that found a REBOOT tearing a turning axis' count (axis_init's clear
    of the decoder under the encoder ISR: Present Position 65 378 after the REBOOT of a shaft at
    -1233, which the move to its goal then drove ~30 000 counts past its limit): every axis
    reaches its goal after the REBOOT, the limits hold."""
    result = scenarios.run_scenario(scenarios.BY_NAME["current-noise"], seed=1,
                                    make=scenarios.avr_board)
    assert result.survived, result.failures


@requires_avr()
def test_reboot_after_a_brownout_recovers_the_mega():
    """The avr tier: after the brown-out's CPU reset simavr put its external interrupts back to
    strict level triggering, a low encoder pin then interrupting every cycle, and each REBOOT
    ended in a watchdog reset (0x40 on every axis); the harness turns that off after every
    reset as at start: the board comes back with 0x01 on every axis and REBOOT recovers it."""
    result = scenarios.run_scenario(scenarios.BY_NAME["brownout"], seed=1,
                                    make=scenarios.avr_board)
    assert result.survived, result.failures


@requires_avr()
def test_a_dead_encoder_channel_stops_the_megas_axis_too():
    """The dead-channel check runs after every port's tick (the Mega's is assembly): the axis
    stops within tens of ms (measured 28.7 / 30.3 ms over 3 seeds), where the encoder ISR's guard
    took 85-218 ms, the shaft 6666 counts out, and some polls went unanswered."""
    result = scenarios.run_scenario(scenarios.BY_NAME["dead"], seed=1, make=scenarios.avr_board)
    assert result.survived, result.failures
    assert result.reaction_s < 0.1
