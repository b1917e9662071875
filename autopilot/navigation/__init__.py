"""Navigation: the mode machine over the commander, its plans, preconditions and set-point switching."""
