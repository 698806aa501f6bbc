# Shared set-up of the long-run chain scripts (sourced, not run): the session's nice, the snapshot's code, the
# interpreter and the renderer.
#
#   SNAP=../snap setsid nohup nice -n 10 benchmarks/CHAIN.sh ... > LOG 2>&1 < /dev/null &
#
# Long runs go from a snapshot of the tree (SNAP, a `git worktree add --detach`), so that editing the checkout
# cannot reach a running worker. Started with setsid, the chain leads its session: the session gets the chain's
# nice, which is what ranks it against other sessions where the kernel groups by session (autogroup;
# conceptact/threads.py, yield_session).
if [ "$(ps -o sid= -p $$ | tr -d ' ')" = "$$" ] && [ -w /proc/self/autogroup ]; then
  echo "$(nice)" > /proc/self/autogroup || true
fi
SNAP=${SNAP:-.}
PY=${PYTHON:-.venv/bin/python}
export PYTHONPATH="$SNAP/src${PYTHONPATH:+:$PYTHONPATH}" MUJOCO_GL=${MUJOCO_GL:-egl}
