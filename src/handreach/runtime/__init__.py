"""Plumbing every command shares: atomic writes and the folder lock (``files``), Ctrl-C and
SIGTERM handled without a half-written file (``interrupts``), and what a long wait is doing
(``progress``). Imports nothing of the arm or the learner."""
