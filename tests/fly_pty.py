"""Runs a command in a pseudo-terminal, as an operator at fly's terminal would.

Usage: fly_pty.py TRIGGER KEY [TRIGGER KEY ...] -- COMMAND [ARGS...]

Echoes everything the command writes. Each time the output (so far, after the previous
trigger) contains the next TRIGGER text, types KEY into the terminal. Exits with the
command's exit status. Standard library only (pty, os, select).
"""
import os
import pty
import select
import sys
import time


def main():
    argv = sys.argv[1:]
    sep = argv.index("--")
    pairs = argv[:sep]
    cmd = argv[sep + 1:]
    steps = list(zip(pairs[0::2], pairs[1::2]))
    pid, fd = pty.fork()
    if pid == 0:
        os.execvp(cmd[0], cmd)
    seen = b""
    status = None
    deadline = time.time() + 600
    while time.time() < deadline:
        r, _, _ = select.select([fd], [], [], 0.1)
        if r:
            try:
                data = os.read(fd, 4096)
            except OSError:
                break
            if not data:
                break
            sys.stdout.buffer.write(data)
            sys.stdout.flush()
            seen += data
            while steps and steps[0][0].encode() in seen:
                trigger, key = steps.pop(0)
                seen = seen[seen.index(trigger.encode()) + len(trigger):]
                os.write(fd, key.encode())
        if status is None:
            done, st = os.waitpid(pid, os.WNOHANG)
            if done:
                status = st
        if status is not None and not r:
            break
    if status is None:
        _, status = os.waitpid(pid, 0)
    sys.exit(os.waitstatus_to_exitcode(status))


main()
