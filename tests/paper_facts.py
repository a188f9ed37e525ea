"""Numbers from the paper and FACTS.md that several test files check the code against.

They are written down here, not derived from reftraj, so the tests can fail.
"""

#: The registered tasks: the paper's BookShelf tasks 1-6 and OpenComputer.
TASK_NAMES = (
    "bookshelf-1",
    "bookshelf-2",
    "bookshelf-3",
    "bookshelf-4",
    "bookshelf-5",
    "bookshelf-6",
    "open-computer",
)

#: Velocity-only lower bound [s] of the straight start-goal line per task (FACTS.md).
TIME_BOUNDS = {
    "bookshelf-1": 0.261,
    "bookshelf-2": 0.248,
    "bookshelf-3": 0.206,
    "bookshelf-4": 0.305,
    "bookshelf-5": 0.305,
    "bookshelf-6": 0.305,
    "open-computer": 0.333,
}
