"""``redres reproduce``: every experiment of the paper, a verdict per claim, and the
report (``run``: the command's entry point; see its docstring for the modules)."""
