"""How a run lives in a process: its guard (timeouts, signals, hard stop), the results-folder
lock, and runs in a child process (``--isolate``)."""
