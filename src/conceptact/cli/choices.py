"""The closed sets a verb's options offer, from ``conceptact.choices`` (which imports nothing heavy), so that
``--help`` never loads the simulator. Tests hold them equal to the task registry.
"""

from typing import get_args

from conceptact.choices import Split, TaskName

TASKS = list(get_args(TaskName))
SPLITS = tuple(s for s in get_args(Split) if s != "all")  # the verbs add "all" where they take it
