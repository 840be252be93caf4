"""The avr tier: the Arduino Mega 2560 build of the firmware run in simavr against the plant.

    from sim_device.avr import AvrBoard, available
    with AvrBoard(axes=3) as board:       # build/avr/hilbridge-mega.elf on the simulated CPU
        status = board.transact(packet)
        board.step(0.5)

The harness library needs the Debian packages simavr libsimavr-dev libelf-dev (`pip install`
builds it then; or `make avr-sim`), the ELF gcc-avr avr-libc arduino-core-avr (`make
firmware-avr`) or a build of your own (AvrBoard(elf=...), `emulate --elf`). See harness.h.
"""

from sim_device.avr.board import AvrBoard, available, unavailable_reason

__all__ = ["AvrBoard", "available", "unavailable_reason"]
