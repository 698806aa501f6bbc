import os

os.environ.setdefault("MUJOCO_GL", "egl")
# Tests compare runs bit for bit: a thread count changed mid-run by the load of the machine would break them.
os.environ.setdefault("CONCEPTACT_WATCH_CORES", "0")
