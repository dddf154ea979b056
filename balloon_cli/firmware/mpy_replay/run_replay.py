# The replay runner (MicroPython): `micropython run_replay.py FAKES_DIR MAIN_PY DATA_JSONL`.
# Runs MAIN_PY unmodified, with the fake camera modules of FAKES_DIR first on sys.path.
import sys

sys.path.insert(0, sys.argv[1])
import replay_state

replay_state.open_data(sys.argv[3])
source = open(sys.argv[2]).read()
try:
    exec(source, {"__name__": "__main__"})
except replay_state.ReplayEnd:
    pass
replay_state.report()
