"""What crosses the wire, seen from beside it: the sniffer's decoding, traces, the pty proxy.

    dynamixel.py   Dynamixel 2.0 bytes cut into packets (both directions) and decoded into
                   instructions, statuses and control-table items by name
    canopen.py     CAN frames decoded as CANopen (NMT, SYNC, EMCY, PDO, SDO, heartbeat)
    trace.py       a session as JSON lines (time, direction, bytes, decoded); the serial tap that
                   turns passing bytes into its entries
    proxy.py       a transparent pty in front of a device node, whose bytes a tap sees
    replay.py      a recorded session sent again to a device, its answers compared with the trace

Nothing here starts a device: a sniffer sits between a program and whatever it talks to.
"""
