# The replay runner (MicroPython):
# `micropython run_replay.py FAKES_DIR MAIN_PY DATA_JSONL [UART_OUT [UART_IN]]`.
# Runs MAIN_PY unmodified, with the fake camera modules of FAKES_DIR first on sys.path;
# what it writes to UART(4) goes to UART_OUT, UART_IN scripts what it reads (replay_state).
import sys

sys.path.insert(0, sys.argv[1])
import replay_state

replay_state.open_data(sys.argv[3])
if len(sys.argv) > 4:
    replay_state.open_uart(sys.argv[4], sys.argv[5] if len(sys.argv) > 5 else None)
source = open(sys.argv[2]).read()
try:
    exec(source, {"__name__": "__main__"})
except replay_state.ReplayEnd:
    pass
replay_state.write_uart()
replay_state.report()
