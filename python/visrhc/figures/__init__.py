"""The figures of a run, a comparison and a study, and the processes that draw them."""
