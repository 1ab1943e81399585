"""Figure functions for the chapter notebooks: each returns ``(fig, ax)``."""
