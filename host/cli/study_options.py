"""Options the study commands share (`hilbridge study bees|energy|montecarlo`, `hilbridge tune
--robust`): where the cases run, the seed, and the Monte Carlo's spread of plants. Each is a
(flags, argparse keyword arguments) pair, the form of a study module's OPTIONS
(host/cli/study.py); add_options() puts them on a parser or group."""

from __future__ import annotations

import argparse

from host.cli.options import positive

DEFAULT_SAMPLES_ROBUST = 100

EXECUTOR_OPTIONS = (
    (("--executor",), {
        "default": "local", "metavar": "E",
        "help": "where the cases run: local (a process per core, default), local:N, serial, "
                "dask://HOST:PORT (a Dask scheduler), dask-local:N (a LocalCluster of N "
                "workers; the dask extra)"}),
    (("--seed",), {"type": int, "default": 0,
                   "help": "the study's seed (default 0): the same seed gives the same results "
                           "on every executor"}),
)


def spread_options(samples: int) -> tuple:
    """--samples (default `samples`) and --tolerance."""
    return (
        (("--samples",), {"type": positive(int, at_most=1_000_000), "default": samples,
                          "metavar": "N", "help": f"perturbed plants (default {samples})"}),
        (("--tolerance",), {
            "metavar": "SPEC",
            "help": "uniform tolerance bands, e.g. motor=10%%,load=20%%,friction=50%% (the "
                    "default); motor: R, L, Kt=Ke; load: the inertia at the motor shaft; "
                    "friction: b and tau_c (a group left out stays nominal)"}),
    )


def add_options(p: argparse.ArgumentParser | argparse._ArgumentGroup, options) -> None:
    for flags, kwargs in options:
        p.add_argument(*flags, **kwargs)
