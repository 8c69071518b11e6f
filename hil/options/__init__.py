"""The command line's choices: the option types and defaults (`arguments`), names
turned into the objects of a run (`setup`), the learners' and the logs' options."""
