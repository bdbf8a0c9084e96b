"""Exit codes of every command (README, "Exit codes")."""

import enum


class ExitCode(enum.IntEnum):
    WON = 0            # solve: a verified plan that wins; batch/sweep: every scenario won
    NOT_ALL_WON = 1    # batch: some scenario did not win
    BAD_INPUT = 2
    LOST = 3           # solve: a plan, but its verification lost the game
    NO_PLAN = 4        # solve: infeasible (with a proof) or no plan found
    INTERRUPTED = 130  # Ctrl-C (143 for SIGTERM, as the shell reports a signal)
